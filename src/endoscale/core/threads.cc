#include "endoscale/core/threads.h"

#include <algorithm>
#include <cstdlib>
#include <thread>
#ifdef __GLIBC__
#include <malloc.h>
#endif

#include "endoscale/core/errors.h"

namespace endoscale {

int ResolveThreadCount(int requested) {
  if (requested < 0) throw OptionError("threads", "must be >= 0 (0 = all cores)");
  if (requested > 0) return requested;
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

void KeepFreedMemoryForReuse() {
#ifdef __GLIBC__
  static const bool done = [] {
    for (const char* user :
         {"MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "GLIBC_TUNABLES"}) {
      if (std::getenv(user)) return false;  // the user's own setting wins
    }
    // 32 MB is glibc's largest mmap threshold on 64-bit systems: blocks above it (a 640x512
    // map of 32 float channels is 42 MB) are still mapped one by one.
    mallopt(M_MMAP_THRESHOLD, 32 << 20);
    mallopt(M_TRIM_THRESHOLD, 512 << 20);
    return true;
  }();
  (void)done;
#endif
}

}  // namespace endoscale
