#pragma once

#include <string>

#include "endoscale/core/camera.h"

namespace endoscale {

// Reads a monocular calibration. Recognised layouts (YAML or JSON, by cv::FileStorage):
//  - OpenCV calibration tools: camera_matrix (3x3 opencv-matrix), distortion_coefficients
//    (1xN or Nx1), image_width, image_height, optional distortion_model;
//  - a stereo file (SCARED's stereo_calib.json): K1 / D1, the left camera, with image_size
//    given as either order of (width, height) -- the order that puts the principal point
//    nearer the image centre is taken; or SCARED's endoscope_calibration.yaml: M1 / D1;
//  - ROS camera_info YAML: camera_matrix {rows, cols, data}, distortion_model ("plumb_bob",
//    "rational_polynomial", "equidistant"), distortion_coefficients {rows, cols, data},
//    image_width, image_height.
// A ROS file with an empty distortion list means no distortion. A file that gives no image size
// (SCARED's) takes fallback_width x fallback_height when they are positive (the caller reads
// them from the images).
// Throws InputError "<path>: <field>: <what>" when the file is missing or does not parse, a
// field is missing, a matrix has the wrong size, or a value is not finite or out of range. The
// file is parsed in a child process that is killed after 5 s: OpenCV 4.6's parser loops forever
// on some malformed YAML, which is then this file's InputError too.
Camera LoadCamera(const std::string& path, int fallback_width = 0, int fallback_height = 0);

// LoadCamera's parse in this process, with no child and no deadline: for the fuzz target
// (fuzz/fuzz_calibration: coverage and the sanitizers must see the parser) and for callers that
// cannot fork. Throws as LoadCamera, but a file on which OpenCV's parser loops makes it loop.
CameraParams ParseCameraInProcess(const std::string& path, int fallback_width = 0,
                                  int fallback_height = 0);

// Writes `camera` as OpenCV FileStorage (camera_matrix, distortion_coefficients,
// distortion_model, image_width, image_height); the format follows the extension (.yaml,
// .yml, .json). Throws InputError if the file cannot be written.
void SaveCamera(const Camera& camera, const std::string& path);

}  // namespace endoscale
