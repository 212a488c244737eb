#include "endoscale/datasets/dataset_readers.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>

#include "endoscale/core/calibration_io.h"
#include "endoscale/core/errors.h"
#include "endoscale/datasets/layout_files.h"
#include "endoscale/datasets/synth_layout.h"
#include "endoscale/io/files.h"

namespace endoscale {
namespace {

namespace fs = std::filesystem;
using datasets_internal::DepthFromPointMap;
using datasets_internal::FirstFolder;
using datasets_internal::SubfoldersStartingWith;

cv::Mat ReadPoints(const fs::path& path) {
  cv::Mat points = ReadImageFile(path.string(), cv::IMREAD_UNCHANGED);
  return points;
}

void WriteFrame(const fs::path& dir, int index, const cv::Mat& image, const cv::Mat& depth,
                const std::string& source) {
  if (depth.size() != image.size()) {
    throw InputError(source, "ground truth is " + std::to_string(depth.cols) + "x" +
                                 std::to_string(depth.rows) + ", its image " +
                                 std::to_string(image.cols) + "x" + std::to_string(image.rows));
  }
  const std::string stem = FrameStem(index);
  WriteImageAtomic((dir / (stem + ".png")).string(), image);
  WriteImageAtomic((dir / (stem + ".depth.tiff")).string(), depth);
}

// SCARED's video frames and their points, when both are there. Returns the frames written.
int ConvertScaredVideo(const fs::path& keyframe, const fs::path& out, const Camera& camera,
                       const ConvertOptions& o) {
  const fs::path video_path = keyframe / "data" / "rgb.mp4";
  const fs::path points_dir = keyframe / "data" / "scene_points";
  if (!fs::exists(video_path) || !fs::is_directory(points_dir)) return 0;
  cv::VideoCapture video(video_path.string());
  if (!video.isOpened()) throw InputError(video_path.string(), "cannot open the video");
  fs::create_directories(out);
  SaveCamera(camera, (out / "camera.yaml").string());
  int written = 0;
  cv::Mat frame;
  for (int i = 0; video.read(frame); ++i) {
    if (!o.Keeps(i, written)) continue;
    char name[64];
    std::snprintf(name, sizeof(name), "scene_points%06d.tiff", i);
    const fs::path points_path = points_dir / name;
    if (!fs::exists(points_path)) break;  // the points end before the video
    if (frame.rows != 2 * camera.height() || frame.cols != camera.width()) {
      throw InputError(video_path.string(),
                       "frames are " + std::to_string(frame.cols) + "x" +
                           std::to_string(frame.rows) + ", expected the left image (" +
                           std::to_string(camera.width()) + "x" + std::to_string(camera.height()) +
                           ") on top of the right");
    }
    const cv::Mat points = ReadPoints(points_path);
    if (points.rows != 2 * camera.height() || points.cols != camera.width()) {
      throw InputError(points_path.string(), "expected the left points on top of the right (" +
                                                 std::to_string(camera.width()) + "x" +
                                                 std::to_string(2 * camera.height()) + ")");
    }
    const cv::Rect left(0, 0, camera.width(), camera.height());
    WriteFrame(out, i, frame(left).clone(), DepthFromPointMap(points(left), points_path.string()),
               points_path.string());
    ++written;
  }
  return written;
}

}  // namespace

std::string ToString(DatasetLayout layout) {
  switch (layout) {
    case DatasetLayout::kSynth:
      return "synth";
    case DatasetLayout::kScared:
      return "scared";
    case DatasetLayout::kHamlyn:
      return "hamlyn";
  }
  return "?";
}

DatasetLayout ParseDatasetLayout(const std::string& name, const std::string& what) {
  for (DatasetLayout l : {DatasetLayout::kSynth, DatasetLayout::kScared, DatasetLayout::kHamlyn}) {
    if (name == ToString(l)) return l;
  }
  throw OptionError(what, "unknown dataset layout '" + name + "' (synth, scared or hamlyn)");
}

DatasetLayout DetectDatasetLayout(const std::string& dir) {
  if (!fs::is_directory(dir)) throw InputError(dir, "dataset folder not found");
  if (fs::exists(fs::path(dir) / "splits.json")) return DatasetLayout::kSynth;
  for (const fs::path& d : SubfoldersStartingWith(dir, "dataset")) {
    for (const fs::path& k : SubfoldersStartingWith(d, "keyframe")) {
      if (fs::exists(k / "endoscope_calibration.yaml")) return DatasetLayout::kScared;
    }
  }
  for (const fs::path& r : SubfoldersStartingWith(dir, "rectified")) {
    if (fs::exists(r / "intrinsics.txt")) return DatasetLayout::kHamlyn;
  }
  throw InputError(dir,
                   "not a known dataset layout: no splits.json (synth), no "
                   "dataset_*/keyframe_*/endoscope_calibration.yaml (SCARED), no "
                   "rectified*/intrinsics.txt (Hamlyn)");
}

void ConvertOptions::Check() const {
  if (max_frames_per_sequence < 0)
    throw OptionError("ConvertOptions.max_frames_per_sequence", "must be >= 0");
  if (every < 1) throw OptionError("ConvertOptions.every", "must be >= 1");
}

bool ConvertOptions::Keeps(int index, int kept) const {
  if (index % every != 0) return false;
  return max_frames_per_sequence == 0 || kept < max_frames_per_sequence;
}

ConvertedDataset ConvertScared(const std::string& dir, const std::string& out_dir,
                               const ConvertOptions& o) {
  o.Check();
  ConvertedDataset result;
  result.root = out_dir;
  for (const fs::path& d : SubfoldersStartingWith(dir, "dataset")) {
    for (const fs::path& k : SubfoldersStartingWith(d, "keyframe")) {
      const fs::path calibration = k / "endoscope_calibration.yaml";
      if (!fs::exists(calibration)) continue;
      const fs::path image_path = k / "Left_Image.png";
      const cv::Mat image = ReadImageFile(image_path.string(), cv::IMREAD_COLOR);
      const Camera camera = LoadCamera(calibration.string(), image.cols, image.rows);
      const std::string name = d.filename().string() + "_" + k.filename().string();
      const fs::path out = fs::path(out_dir) / name;
      const fs::path depth_path = k / "left_depth_map.tiff";
      if (fs::exists(depth_path)) {
        fs::create_directories(out);
        SaveCamera(camera, (out / "camera.yaml").string());
        WriteFrame(out, 0, image, DepthFromPointMap(ReadPoints(depth_path), depth_path.string()),
                   depth_path.string());
        result.sequences.push_back(name);
        ++result.frames;
      }
      const int video_frames =
          ConvertScaredVideo(k, fs::path(out_dir) / (name + "_video"), camera, o);
      if (video_frames > 0) {
        result.sequences.push_back(name + "_video");
        result.frames += video_frames;
      }
    }
  }
  if (result.frames == 0) throw InputError(dir, "no SCARED keyframe with ground truth found");
  return result;
}

ConvertedDataset ConvertHamlyn(const std::string& dir, const std::string& out_dir,
                               const ConvertOptions& o) {
  o.Check();
  ConvertedDataset result;
  result.root = out_dir;
  for (const fs::path& r : SubfoldersStartingWith(dir, "rectified")) {
    const fs::path intrinsics = r / "intrinsics.txt";
    if (!fs::exists(intrinsics)) continue;
    const fs::path images = FirstFolder(r, {"image01", "color"});
    const fs::path depths = FirstFolder(r, {"depth01", "depth"});
    if (images.empty()) throw InputError(r.string(), "no image01/ or color/ folder");
    if (depths.empty()) throw InputError(r.string(), "no depth01/ or depth/ folder");
    std::vector<fs::path> frames;
    for (const auto& entry : fs::directory_iterator(images)) {
      if (HasImageExtension(entry.path().string())) frames.push_back(entry.path());
    }
    std::sort(frames.begin(), frames.end());
    const fs::path out = fs::path(out_dir) / r.filename();
    int written = 0;
    for (size_t i = 0; i < frames.size(); ++i) {
      if (!o.Keeps(static_cast<int>(i), written)) continue;
      const fs::path depth_path = depths / (frames[i].stem().string() + ".png");
      if (!fs::exists(depth_path)) continue;  // frames without ground truth are not evaluated
      const cv::Mat image = ReadImageFile(frames[i].string(), cv::IMREAD_COLOR);
      const cv::Mat raw = ReadImageFile(depth_path.string(), cv::IMREAD_UNCHANGED);
      if (raw.type() != CV_16U)
        throw InputError(depth_path.string(), "expected a 16-bit depth PNG (mm)");
      if (written == 0) {
        const CameraParams p =
            datasets_internal::ReadHamlynIntrinsics(intrinsics.string(), image.cols, image.rows);
        fs::create_directories(out);
        SaveCamera(Camera(p, intrinsics.string()), (out / "camera.yaml").string());
      }
      cv::Mat depth;
      raw.convertTo(depth, CV_32F);
      WriteFrame(out, static_cast<int>(i), image, depth, depth_path.string());
      ++written;
    }
    if (written > 0) {
      result.sequences.push_back(r.filename().string());
      result.frames += written;
    }
  }
  if (result.frames == 0) throw InputError(dir, "no Hamlyn frame with ground truth found");
  return result;
}

}  // namespace endoscale
