// The calibration loader (core/calibration_io.h LoadCamera) on any bytes: OpenCV YAML / JSON,
// ROS camera_info, SCARED's stereo JSON and endoscope_calibration.yaml. The suffix follows the
// content (JSON when it opens with '{'), as a user's file would be named. OpenCV 4.6's YAML
// parser loops forever on some inputs (LoadCamera's child process guards against it): run this
// target with -fork=N -ignore_timeouts=1 to go on past them.

#include <cstdint>

#include "endoscale/core/calibration_io.h"
#include "endoscale/core/errors.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  size_t first = 0;
  while (first < size && (data[first] == ' ' || data[first] == '\n' || data[first] == '\r'))
    ++first;
  const bool json = first < size && data[first] == '{';
  const std::string path =
      endoscale::fuzz::WriteInput(data, size, json ? "camera.json" : "camera.yaml");
  try {
    // A fallback size, as the dataset readers give for SCARED's files (which hold none).
    // In this process (LoadCamera parses in a child, out of the fuzzer's sight).
    const endoscale::Camera camera(endoscale::ParseCameraInProcess(path, 320, 256), path);
  } catch (const endoscale::InputError&) {
  }
  return 0;
}
