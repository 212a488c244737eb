#include "endoscale/checkpoint/device.h"

#include <gtest/gtest.h>
#include <torch/cuda.h>

#include <string>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

// The OptionError CheckDevice throws for `device`, or "" when it accepts it.
std::string Refusal(const std::string& device) {
  try {
    CheckDevice("Options.device", device);
  } catch (const OptionError& e) {
    EXPECT_EQ(e.field(), "Options.device");
    return e.problem();
  }
  return "";
}

TEST(CheckDevice, AcceptsTheCpuAndRefusesWhatIsNoDevice) {
  EXPECT_EQ(Refusal("cpu"), "");
  EXPECT_EQ(Refusal("cpu:0"), "");
  EXPECT_EQ(Refusal("toaster"), "'toaster' is not a device (cpu, cuda, cuda:N)");
  EXPECT_EQ(Refusal(""), "'' is not a device (cpu, cuda, cuda:N)");
  EXPECT_EQ(Refusal("cuda:x"), "'cuda:x' is not a device (cpu, cuda, cuda:N)");
  EXPECT_EQ(Refusal("mps"), "'mps': only cpu and cuda devices are supported");
}

TEST(IsCpuDevice, ReadsTheNameAsLibTorchDoes) {
  EXPECT_TRUE(IsCpuDevice("cpu"));
  EXPECT_TRUE(IsCpuDevice("cpu:0"));
  EXPECT_FALSE(IsCpuDevice("cuda"));
  EXPECT_FALSE(IsCpuDevice("cuda:1"));
  EXPECT_FALSE(IsCpuDevice("cpux"));  // not a device: CheckDevice refuses it
  EXPECT_FALSE(IsCpuDevice(""));
}

TEST(CheckDevice, RefusesCudaThatThisLibTorchCannotReach) {
  const auto gpus = static_cast<int>(torch::cuda::device_count());
  if (gpus == 0) {  // Debian's libtorch-dev, or a CUDA build on a machine without a GPU
    EXPECT_NE(Refusal("cuda").find("has no CUDA or sees no GPU"), std::string::npos);
    EXPECT_NE(Refusal("cuda:0").find("-DTorch_DIR"), std::string::npos);
  } else {
    EXPECT_EQ(Refusal("cuda"), "");
    EXPECT_EQ(Refusal("cuda:" + std::to_string(gpus - 1)), "");
    EXPECT_NE(Refusal("cuda:" + std::to_string(gpus)).find("this machine has"), std::string::npos);
  }
}

}  // namespace
}  // namespace endoscale
