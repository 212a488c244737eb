#include "endoscale/core/progress.h"

#include <iomanip>

namespace endoscale {

ProgressBar::ProgressBar(std::ostream& out, bool enabled, int total)
    : out_(out), enabled_(enabled), total_(total) {}

void ProgressBar::Tick(int done) {
  if (!enabled_) return;
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double fps = s > 0 ? done / s : 0;
  out_ << "\r[" << done;
  if (total_ > 0) out_ << "/" << total_;
  out_ << "] " << std::fixed << std::setprecision(1) << fps << " fps";
  if (total_ > 0 && fps > 0)
    out_ << ", " << std::setprecision(0) << (total_ - done) / fps << " s left";
  out_ << "   " << std::flush;
}

void ProgressBar::Done() {
  if (enabled_) out_ << "\n";
}

}  // namespace endoscale
