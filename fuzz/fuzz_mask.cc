// The mask reader and the mask's interpretation: a PNG decoded as `pose --mask` reads it, then
// the pose solver's reading of it as labels or binary (pose/instrument_pose.h) at a camera of
// its size. Inputs that are no PNG are taken as a raw mask: two bytes of size, then pixels.

#include <algorithm>
#include <cstdint>
#include <opencv2/imgcodecs.hpp>

#include "endoscale/core/camera.h"
#include "endoscale/core/errors.h"
#include "endoscale/io/files.h"
#include "endoscale/pose/instrument_pose.h"
#include "fuzz_input.h"

namespace {

endoscale::Camera CameraOfSize(int width, int height) {
  endoscale::CameraParams p;
  p.width = width;
  p.height = height;
  p.fx = p.fy = 0.9 * std::max(width, height);
  p.cx = (width - 1) / 2.0;
  p.cy = (height - 1) / 2.0;
  return endoscale::Camera(p);
}

void Interpret(const cv::Mat& mask) {
  if (mask.empty() || mask.cols > 512 || mask.rows > 512) return;  // the pose's cost, not a bug
  try {
    endoscale::EstimateInstrumentPoses(mask, CameraOfSize(mask.cols, mask.rows));
  } catch (const endoscale::InputError&) {
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (endoscale::fuzz::StartsWith(data, size, "\x89PNG")) {
    const std::string path = endoscale::fuzz::WriteInput(data, size, "mask.png");
    try {
      Interpret(endoscale::ReadImageFile(path, cv::IMREAD_UNCHANGED));
    } catch (const endoscale::InputError&) {
    }
    return 0;
  }
  if (size < 2) return 0;
  const int width = 8 + data[0] % 121, height = 8 + data[1] % 121;
  cv::Mat mask(height, width, CV_8U, cv::Scalar(0));
  const size_t n = std::min(mask.total(), size - 2);
  std::copy(data + 2, data + 2 + n, mask.data);
  Interpret(mask);
  return 0;
}
