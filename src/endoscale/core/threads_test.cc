#include "endoscale/core/threads.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <vector>
#ifdef __GLIBC__
#include <malloc.h>
#endif

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

TEST(ResolveThreadCount, ZeroIsEveryCoreAndNegativeIsRefused) {
  EXPECT_EQ(ResolveThreadCount(3), 3);
  EXPECT_GE(ResolveThreadCount(0), 1);
  EXPECT_THROW(ResolveThreadCount(-1), OptionError);
}

#ifdef __GLIBC__
char* volatile g_escaped = nullptr;  // so that the compiler keeps the allocation

// Bytes glibc holds as free for reuse after a block of `bytes` was written and freed.
size_t HeldAfterFreeing(size_t bytes) {
  char* block = static_cast<char*>(std::malloc(bytes));
  g_escaped = block;
  std::memset(block, 1, bytes);  // touched, as a frame's tensor is
  std::free(block);
  return mallinfo2().fordblks;
}

TEST(KeepFreedMemoryForReuse, AFreedFrameSizedBlockStaysInTheProcess) {
  if (std::getenv("MALLOC_MMAP_THRESHOLD_") || std::getenv("MALLOC_TRIM_THRESHOLD_") ||
      std::getenv("GLIBC_TUNABLES")) {
    GTEST_SKIP() << "the user's malloc settings are kept";
  }
  const size_t frame = 12u << 20;  // a 480x384 map of 16 float channels
  // glibc's default: a block this size is mapped on its own and unmapped when freed.
  EXPECT_LT(HeldAfterFreeing(frame), frame);
  KeepFreedMemoryForReuse();
  KeepFreedMemoryForReuse();  // idempotent
  EXPECT_GE(HeldAfterFreeing(frame), frame);
}
#endif

}  // namespace
}  // namespace endoscale
