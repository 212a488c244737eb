#pragma once

#include <string>

namespace endoscale {

// The version of this build: `git describe --always --dirty` of the source tree when it was
// configured (CMake), else the project version ("0.1.0"). Recorded in every run's outputs, so
// that a result names the code that made it.
std::string EndoscaleVersion();

}  // namespace endoscale
