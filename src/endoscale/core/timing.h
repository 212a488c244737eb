#pragma once

#include <chrono>

namespace endoscale {

// Milliseconds of the steady clock since `start`: the one timer behind every timings_ms field
// and benchmark figure.
inline double MsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

}  // namespace endoscale
