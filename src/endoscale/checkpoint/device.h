#pragma once

// The LibTorch device a network runs or trains on, by the name users give it ("cpu", "cuda",
// "cuda:N"): the one check that every options struct with a device field makes.

#include <string>

namespace endoscale {

// Throws OptionError naming `field` when `device` is not a name LibTorch parses ("toaster"),
// names a CUDA device while this LibTorch has none (Debian's libtorch-dev is CPU-only; a CUDA
// build is found with -DTorch_DIR, README "Build against another LibTorch") or sees no GPU, or
// names cuda:N beyond the GPUs it sees. Other device types (mps, xla, ...) are refused too:
// the project moves its tensors only between the CPU and CUDA.
void CheckDevice(const std::string& field, const std::string& device);

// Whether LibTorch reads `device` as the CPU: "cpu" or "cpu:N". False for CUDA and for names it
// does not parse (CheckDevice says what is wrong with those). Code that treats the CPU apart
// (its bf16 support, its thread count) asks this rather than comparing with "cpu".
bool IsCpuDevice(const std::string& device);

}  // namespace endoscale
