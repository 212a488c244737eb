#pragma once

#include <chrono>
#include <ostream>

namespace endoscale {

// A one-line progress bar, "[done/total] fps, s left", redrawn in place with '\r'. Writes
// nothing unless `enabled` (callers enable it for a terminal only, so that logs stay clean).
class ProgressBar {
 public:
  ProgressBar(std::ostream& out, bool enabled, int total);
  void Tick(int done);
  void Done();  // ends the line

 private:
  std::ostream& out_;
  bool enabled_;
  int total_;
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
};

}  // namespace endoscale
