#pragma once

namespace endoscale {

// The number of threads a `--threads N` option asks for: N when N > 0, else every core of the
// machine (at least 1). Throws InputError for N < 0.
int ResolveThreadCount(int requested);

// Has glibc keep freed memory in the process for the next allocation of its size, instead of
// handing every large block back to the kernel (its default: blocks over a threshold that
// starts at 128 KB are mmap'ed and unmapped one by one, and the heap's top is trimmed), so
// that each frame's tensors and images do not page-fault and zero their memory again. The
// memory held stays that of the largest frame. Measured (docs/results.md): the depth
// decoder's 480x384 pass 130 -> 38 ms on a 2-core AMD EPYC, how much depending on the heap's
// history before. Process-wide and idempotent; a no-op without glibc, or where the user set
// MALLOC_MMAP_THRESHOLD_, MALLOC_TRIM_THRESHOLD_ or GLIBC_TUNABLES. The model loaders call it.
void KeepFreedMemoryForReuse();

}  // namespace endoscale
