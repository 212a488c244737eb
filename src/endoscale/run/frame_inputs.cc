#include "endoscale/run/frame_inputs.h"

#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <vector>

#include "endoscale/core/errors.h"
#include "endoscale/io/files.h"
#include "endoscale/io/relative_map.h"

namespace endoscale {

namespace fs = std::filesystem;

std::string SizeText(int width, int height) {
  return std::to_string(width) + "x" + std::to_string(height);
}

namespace {

// Where a frame's mask and relative map are looked for in a folder, in this order.
const std::vector<std::string> kMaskSuffixes = {".mask.png", ".png"};
const std::vector<std::string> kRelativeSuffixes = {".tiff", ".tif", ".npy", ".png"};

// `spec` itself when it is a file that exists, else <spec>/<stem><suffix> for the first suffix
// that exists; none when nothing does.
std::optional<std::string> FindExistingByStem(const std::string& spec, const std::string& stem,
                                              const std::vector<std::string>& suffixes) {
  if (!fs::is_directory(spec)) return fs::exists(spec) ? std::optional(spec) : std::nullopt;
  for (const auto& suffix : suffixes) {
    const fs::path p = fs::path(spec) / (stem + suffix);
    if (fs::exists(p)) return p.string();
  }
  return std::nullopt;
}

// FindExistingByStem, or an InputError naming what was looked for.
std::string FindByStem(const std::string& spec, const std::string& stem,
                       const std::vector<std::string>& suffixes, const std::string& what) {
  if (auto found = FindExistingByStem(spec, stem, suffixes)) return *found;
  if (!fs::is_directory(spec)) throw InputError(spec, what + " not found");
  std::string tried;
  for (const auto& suffix : suffixes) tried += (tried.empty() ? "" : ", ") + stem + suffix;
  throw InputError(spec, "no " + what + " for frame " + stem + " (looked for " + tried + ")");
}

}  // namespace

std::string CalibrationSizeProblem(const cv::Size& image_size, const Camera& camera,
                                   const std::string& camera_path, const std::string& where) {
  if (image_size.width == camera.width() && image_size.height == camera.height()) return {};
  // A camera made in memory (FramePipeline's, the Python module's) has no file to name.
  return (camera_path.empty() ? std::string("the camera") : camera_path) + " is calibrated for " +
         SizeText(camera.width(), camera.height()) + ", the frames are " +
         SizeText(image_size.width, image_size.height) + " (" + where +
         "): give a calibration for this size, or resize the frames to " +
         SizeText(camera.width(), camera.height());
}

cv::Mat ReadFrameMask(const RunOptions& o, const std::string& stem, const cv::Size& frame_size) {
  const std::string path = FindByStem(o.mask, stem, kMaskSuffixes, "mask");
  cv::Mat mask = ReadImageFile(path, cv::IMREAD_UNCHANGED);
  if (mask.size() != frame_size) {
    throw InputError(path, "mask is " + SizeText(mask.cols, mask.rows) + ", the frames " +
                               SizeText(frame_size.width, frame_size.height) +
                               ": give masks of the frames' size");
  }
  return mask;
}

cv::Mat ReadFrameRelative(const RunOptions& o, const std::string& stem,
                          const cv::Size& frame_size) {
  const std::string path = FindByStem(o.relative_depth, stem, kRelativeSuffixes, "relative depth");
  cv::Mat relative = ReadRelativeMap(path);
  if (relative.size() != frame_size) {
    throw InputError(path, "relative depth map is " + SizeText(relative.cols, relative.rows) +
                               ", the frame " + SizeText(frame_size.width, frame_size.height) +
                               ": give maps of the frames' size");
  }
  return relative;
}

FieldStop CheckFirstFrame(FrameSource& source, const RunOptions& o, const Camera& camera) {
  std::string stem, error, where;
  cv::Mat image;
  if (!source.PeekFirst(stem, image, error, where)) {
    throw InputError(o.input, "no frame selected (check --start / --end / --every)");
  }
  if (image.empty()) {  // unreadable: reported as that frame's error, the run goes on
    FieldStop none;
    none.inside = cv::Mat(camera.height(), camera.width(), CV_8U, cv::Scalar(255));
    none.note = "not looked for: the first frame cannot be read";
    return none;
  }
  const std::string problem = CalibrationSizeProblem(image.size(), camera, o.camera_path, where);
  if (!problem.empty()) throw InputError(problem);
  // A missing one is that frame's error, not the run's.
  if (!o.mask.empty() && FindExistingByStem(o.mask, stem, kMaskSuffixes)) {
    ReadFrameMask(o, stem, image.size());
  }
  if (!o.relative_depth.empty() && FindExistingByStem(o.relative_depth, stem, kRelativeSuffixes)) {
    ReadFrameRelative(o, stem, image.size());
  }
  return DetectFieldStop(image, o.field_stop);
}

}  // namespace endoscale
