// The restricted unpickler (checkpoint/pickle.h Unpickle) on any bytes, with a persistent-id
// loader that gives each storage a small tensor of its claimed element count (bounded, as the
// checkpoint reader bounds it by the file).

#include <ATen/ATen.h>

#include <cstdint>

#include "endoscale/checkpoint/pickle.h"
#include "endoscale/core/errors.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto load = [](const endoscale::PickleList& id) -> at::Tensor {
    if (id.size() < 5) throw endoscale::InputError("fuzz", "persistent id: too short");
    return at::zeros({4}, at::kFloat);
  };
  try {
    endoscale::Unpickle(data, size, load, "fuzz");
  } catch (const endoscale::InputError&) {
  }
  return 0;
}
