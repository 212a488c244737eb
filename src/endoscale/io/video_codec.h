#pragma once

// Frames through a lossy codec and back, for training and test data with the artefacts real
// recordings have (blocks, ringing, smeared fine texture).

#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

namespace endoscale {

// Encodes `frames` (8-bit BGR, one size) as one H.264 video at 25 frames/s with FFmpeg's
// defaults as OpenCV 4.6 writes them (x264, its default rate factor; no quality setting in this
// OpenCV), decodes it and replaces each frame by its decoded image. `scratch_path` (.mp4) is
// written and removed. Throws InputError naming it when FFmpeg cannot write or read the video,
// and for frames of different sizes or types.
void ThroughH264(std::vector<cv::Mat>& frames, const std::string& scratch_path);

// Through JPEG at `quality` (1-100) and back, one frame. Throws InputError for a quality out of
// range.
cv::Mat ThroughJpeg(const cv::Mat& frame, int quality);

}  // namespace endoscale
