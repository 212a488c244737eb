#include "endoscale/core/threads.h"

#include <algorithm>
#include <thread>

#include "endoscale/core/errors.h"

namespace endoscale {

int ResolveThreadCount(int requested) {
  if (requested < 0) throw OptionError("threads", "must be >= 0 (0 = all cores)");
  if (requested > 0) return requested;
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

}  // namespace endoscale
