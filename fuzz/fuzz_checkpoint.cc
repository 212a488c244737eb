// Both torch.save container formats (zip and legacy) through checkpoint/checkpoint.h
// LoadCheckpoint, and the state dict a network would take from them.

#include <cstdint>

#include "endoscale/checkpoint/checkpoint.h"
#include "endoscale/core/errors.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = endoscale::fuzz::WriteInput(data, size, "weights.pth");
  try {
    const endoscale::Checkpoint checkpoint = endoscale::LoadCheckpoint(path);
    endoscale::ExtractStateDict(checkpoint);
  } catch (const endoscale::InputError&) {
  }
  return 0;
}
