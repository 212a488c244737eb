#include "endoscale/checkpoint/device.h"

#include <c10/core/Device.h>
#include <c10/util/Exception.h>
#include <torch/cuda.h>

#include "endoscale/core/errors.h"

namespace endoscale {

void CheckDevice(const std::string& field, const std::string& device) {
  c10::Device parsed(c10::kCPU);
  try {
    parsed = c10::Device(device);
  } catch (const c10::Error&) {
    throw OptionError(field, "'" + device + "' is not a device (cpu, cuda, cuda:N)");
  }
  if (parsed.is_cpu()) return;
  if (!parsed.is_cuda()) {
    throw OptionError(field, "'" + device + "': only cpu and cuda devices are supported");
  }
  const auto gpus = static_cast<int64_t>(torch::cuda::device_count());
  if (gpus == 0) {
    throw OptionError(field, "'" + device +
                                 "' requested but this LibTorch has no CUDA or sees no GPU "
                                 "(build against a CUDA LibTorch with -DTorch_DIR)");
  }
  if (parsed.has_index() && parsed.index() >= gpus) {
    throw OptionError(field, "'" + device + "' requested but this machine has " +
                                 std::to_string(gpus) + " GPU" + (gpus == 1 ? "" : "s") +
                                 " (cuda:0 .. cuda:" + std::to_string(gpus - 1) + ")");
  }
}

bool IsCpuDevice(const std::string& device) {
  try {
    return c10::Device(device).is_cpu();
  } catch (const c10::Error&) {
    return false;
  }
}

}  // namespace endoscale
