#pragma once

// What a run reads for a frame besides its image, checked against the frames before any work:
// the given masks and relative maps (matched by the frame's stem) and the calibration's size.

#include <opencv2/core/mat.hpp>
#include <string>

#include "endoscale/core/camera.h"
#include "endoscale/perception/field_stop.h"
#include "endoscale/run/frame_source.h"
#include "endoscale/run/run_pipeline.h"

namespace endoscale {

// "WxH": how messages and the run's settings write a size.
std::string SizeText(int width, int height);

// Why a frame of `image_size` cannot be used with `camera` (calibrated in `camera_path`), with
// the fix; empty when the sizes agree. `where` names the frame; an empty `camera_path` reads
// "the camera".
std::string CalibrationSizeProblem(const cv::Size& image_size, const Camera& camera,
                                   const std::string& camera_path, const std::string& where);

// The given mask (o.mask: a file, or a folder holding <stem>.mask.png / <stem>.png) of frame
// `stem`, checked against the frames' size. Throws InputError naming the file (or what was
// looked for) when it is missing, unreadable or of another size.
cv::Mat ReadFrameMask(const RunOptions& o, const std::string& stem, const cv::Size& frame_size);

// The given relative map (o.relative_depth: a file, or a folder holding <stem>.tiff / .tif /
// .npy / .png) of frame `stem`, checked against the frames' size; throws as ReadFrameMask.
cv::Mat ReadFrameRelative(const RunOptions& o, const std::string& stem, const cv::Size& frame_size);

// Before any work: the first frame of `source` against the calibration, and its mask and
// relative map (when they exist) against the frame. Throws InputError naming the file, what is
// wrong and the fix. Returns the field stop found on it (every pixel inside when the frame
// cannot be read: that is then the frame's own error).
FieldStop CheckFirstFrame(FrameSource& source, const RunOptions& o, const Camera& camera);

}  // namespace endoscale
