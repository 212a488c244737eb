#pragma once

// What a person looks at: the depth colour-mapped and the instruments drawn on the image.

#include <opencv2/core/mat.hpp>
#include <string>
#include <utility>
#include <vector>

#include "endoscale/core/camera.h"
#include "endoscale/pose/instrument_pose.h"

namespace endoscale {

// The depth map (CV_32F, mm, 0 unknown) as BGR with OpenCV's TURBO colour map between its 2nd
// and 98th percentiles (near = red, far = blue); unknown pixels are black.
cv::Mat ColorizeDepth(const cv::Mat& depth_mm);

// The range ColorizeDepth maps (mm): the 2nd and 98th percentiles of the known depths, or
// (0, 0) when none is known.
std::pair<float, float> DepthColorRange(const cv::Mat& depth_mm);

// What `run` writes as <stem>.depth.png: ColorizeDepth's image above a legend strip (the colour
// bar from near to far, labelled in mm), encoded as PNG whose tEXt chunks give the range:
// "endoscale:near_mm", "endoscale:far_mm", "endoscale:unit" (mm) and "endoscale:colormap". The
// top depth_mm.rows rows are pixel-aligned with the frame.
std::vector<uchar> DepthPngWithLegend(const cv::Mat& depth_mm);

// `chunks` (keyword, text) inserted into PNG bytes after the IHDR chunk as tEXt chunks (with
// their CRC-32). A check fails when `png` is not a PNG.
std::vector<uchar> AddPngTextChunks(const std::vector<uchar>& png,
                                    const std::vector<std::pair<std::string, std::string>>& chunks);

// The image (BGR) with each solved instrument's two edges (green), its axis (yellow) and tip
// (red circle) drawn through the camera's distortion, a label by each instrument ("#id ok 52 mm":
// its id, status and tip depth), and `caption` at the top, wrapped to the image's width; text is
// sized to the image (legible at 320 px wide).
cv::Mat DrawOverlay(const cv::Mat& bgr, const PoseEstimate& poses, const Camera& camera,
                    const std::string& caption);

}  // namespace endoscale
