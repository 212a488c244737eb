#pragma once

namespace endoscale {

// The number of threads a `--threads N` option asks for: N when N > 0, else every core of the
// machine (at least 1). Throws InputError for N < 0.
int ResolveThreadCount(int requested);

}  // namespace endoscale
