// The relative-map readers (io/relative_map.h ReadRelativeMap, io/npy.h ReadNpy): .npy,
// float TIFF and 16-bit PNG, the format chosen by the content's magic bytes as a file's name
// would say it.

#include <cstdint>

#include "endoscale/core/errors.h"
#include "endoscale/io/npy.h"
#include "endoscale/io/relative_map.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using endoscale::fuzz::StartsWith;
  const bool npy = StartsWith(data, size, "\x93NUMPY");
  const char* name = npy ? "map.npy" : StartsWith(data, size, "\x89PNG") ? "map.png" : "map.tiff";
  const std::string path = endoscale::fuzz::WriteInput(data, size, name);
  try {
    endoscale::ReadRelativeMap(path);
  } catch (const endoscale::InputError&) {
  }
  if (npy) {
    try {
      const endoscale::NpyArray a = endoscale::ReadNpy(path);
      endoscale::NpyToMat(a, path);
    } catch (const endoscale::InputError&) {
    }
  }
  return 0;
}
