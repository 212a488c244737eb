#include "endoscale/datasets/training_sequences.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>

#include "endoscale/core/calibration_io.h"
#include "endoscale/core/errors.h"
#include "endoscale/core/nearest_name.h"
#include "endoscale/datasets/layout_files.h"
#include "endoscale/datasets/synth_layout.h"
#include "endoscale/io/files.h"

namespace endoscale {
namespace {

namespace fs = std::filesystem;
using datasets_internal::FirstFolder;
using datasets_internal::SubfoldersStartingWith;

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

bool HasVideoExtension(const fs::path& path) {
  static const char* kExtensions[] = {".mp4", ".avi", ".mkv", ".mov", ".m4v", ".webm"};
  const std::string ext = Lower(path.extension().string());
  return std::any_of(std::begin(kExtensions), std::end(kExtensions),
                     [&](const char* e) { return ext == e; });
}

std::vector<fs::path> SortedEntries(const fs::path& dir) {
  std::vector<fs::path> out;
  for (const auto& entry : fs::directory_iterator(dir)) out.push_back(entry.path());
  std::sort(out.begin(), out.end());
  return out;
}

// The frame images of a folder, sorted, by run's rule (io/files.h FrameFileSkipReason: masks,
// run's outputs and synth's ground truth beside them are not frames).
std::vector<std::string> FrameImages(const fs::path& dir) {
  std::vector<std::string> images;
  for (const fs::path& p : SortedEntries(dir)) {
    if (!fs::is_regular_file(p) || !FrameFileSkipReason(p.filename().string()).empty()) continue;
    images.push_back(p.string());
  }
  return images;
}

struct VideoInfo {
  cv::Size size;
  int frames = 0;
};

// The frame size and count of a video: the count its container declares, else counted by
// decoding it.
VideoInfo ReadVideoInfo(const fs::path& path) {
  cv::VideoCapture video(path.string());
  if (!video.isOpened()) throw InputError(path.string(), "cannot open the video");
  cv::Mat frame;
  if (!video.read(frame) || frame.empty())
    throw InputError(path.string(), "the video has no frame that can be decoded");
  VideoInfo info{frame.size(), static_cast<int>(video.get(cv::CAP_PROP_FRAME_COUNT))};
  if (info.frames <= 0) {
    info.frames = 1;
    while (video.read(frame)) ++info.frames;
  }
  return info;
}

void CheckCalibrationSize(const CameraParams& camera, cv::Size frames, const std::string& source,
                          const std::string& calibration) {
  if (camera.width == frames.width && camera.height == frames.height) return;
  throw InputError(calibration, "is calibrated for " + std::to_string(camera.width) + "x" +
                                    std::to_string(camera.height) + ", the frames of " + source +
                                    " are " + std::to_string(frames.width) + "x" +
                                    std::to_string(frames.height) +
                                    ": give a calibration for this size, or resize the frames");
}

std::vector<TrainingSequence> ListSynth(const fs::path& dir) {
  std::vector<std::string> names;
  for (const char* split : {"train", "val", "test"}) {
    for (const std::string& n : ReadSplit(dir.string(), split)) names.push_back(n);
  }
  std::sort(names.begin(), names.end());
  names.erase(std::unique(names.begin(), names.end()), names.end());
  std::vector<TrainingSequence> out;
  for (const std::string& name : names) {
    TrainingSequence s;
    s.name = name;
    const fs::path folder = dir / name;
    s.camera_source = (folder / "camera.yaml").string();
    s.camera = LoadCamera(s.camera_source).params();
    for (const std::string& stem : SequenceFrameStems(folder.string())) {
      s.images.push_back((folder / (stem + ".png")).string());
      const fs::path depth = folder / (stem + ".depth.tiff");
      s.depths.push_back(fs::exists(depth) ? depth.string() : "");
      const fs::path truth = folder / (stem + ".json");
      s.poses.push_back(fs::exists(truth) ? truth.string() : "");
      const fs::path labels = folder / (stem + ".mask.png");
      s.labels.push_back(fs::exists(labels) ? labels.string() : "");
    }
    s.frames = static_cast<int>(s.images.size());
    s.depth_format = DepthFileFormat::kFloatTiffMm;
    out.push_back(std::move(s));
  }
  return out;
}

std::vector<TrainingSequence> ListScared(const fs::path& dir) {
  std::vector<TrainingSequence> out;
  for (const fs::path& d : SubfoldersStartingWith(dir, "dataset")) {
    for (const fs::path& k : SubfoldersStartingWith(d, "keyframe")) {
      const fs::path calibration = k / "endoscope_calibration.yaml";
      if (!fs::exists(calibration)) continue;
      const std::string name = d.filename().string() + "/" + k.filename().string();
      const fs::path keyframe = k / "Left_Image.png", keyframe_depth = k / "left_depth_map.tiff";
      if (fs::exists(keyframe) && fs::exists(keyframe_depth)) {
        // The keyframe and its full ground truth: one frame, so validation only.
        TrainingSequence s;
        s.name = name + "/keyframe";
        s.images = {keyframe.string()};
        const cv::Mat image = ReadImageFile(keyframe.string(), cv::IMREAD_COLOR);
        s.camera_source = calibration.string();
        s.camera = LoadCamera(s.camera_source, image.cols, image.rows).params();
        CheckCalibrationSize(s.camera, image.size(), keyframe.string(), s.camera_source);
        s.frames = 1;
        s.depth_format = DepthFileFormat::kScaredPoints;
        s.depths = {keyframe_depth.string()};
        out.push_back(std::move(s));
      }
      const fs::path video = k / "data" / "rgb.mp4";
      if (!fs::exists(video)) continue;
      const VideoInfo info = ReadVideoInfo(video);
      if (info.size.height % 2 != 0) {
        throw InputError(video.string(), "frames are " + std::to_string(info.size.width) + "x" +
                                             std::to_string(info.size.height) +
                                             ": expected the left image on top of the right");
      }
      TrainingSequence s;
      s.name = name;
      s.camera_source = calibration.string();
      s.camera = LoadCamera(s.camera_source, info.size.width, info.size.height / 2).params();
      CheckCalibrationSize(s.camera, {info.size.width, info.size.height / 2}, video.string(),
                           s.camera_source);
      s.video = video.string();
      s.stacked_stereo = true;
      s.frames = info.frames;
      const fs::path points = k / "data" / "scene_points";
      if (fs::is_directory(points)) {
        s.depth_format = DepthFileFormat::kScaredPointsTop;
        for (int i = 0; i < s.frames; ++i) {
          char name[64];
          std::snprintf(name, sizeof(name), "scene_points%06d.tiff", i);
          s.depths.push_back(fs::exists(points / name) ? (points / name).string() : "");
        }
      }
      out.push_back(std::move(s));
    }
  }
  return out;
}

std::vector<TrainingSequence> ListHamlyn(const fs::path& dir) {
  std::vector<TrainingSequence> out;
  for (const fs::path& r : SubfoldersStartingWith(dir, "rectified")) {
    const fs::path intrinsics = r / "intrinsics.txt";
    if (!fs::exists(intrinsics)) continue;
    const fs::path images = FirstFolder(r, {"image01", "color"});
    if (images.empty()) throw InputError(r.string(), "no image01/ or color/ folder");
    TrainingSequence s;
    s.name = r.filename().string();
    s.images = FrameImages(images);
    if (s.images.empty()) throw InputError(images.string(), "holds no image");
    const cv::Mat first = ReadImageFile(s.images.front(), cv::IMREAD_COLOR);
    s.camera = datasets_internal::ReadHamlynIntrinsics(intrinsics.string(), first.cols, first.rows);
    s.camera_source = intrinsics.string();
    s.frames = static_cast<int>(s.images.size());
    const fs::path depths = FirstFolder(r, {"depth01", "depth"});
    if (!depths.empty()) {
      s.depth_format = DepthFileFormat::kUint16PngMm;
      for (const std::string& image : s.images) {
        const fs::path d = depths / (fs::path(image).stem().string() + ".png");
        s.depths.push_back(fs::exists(d) ? d.string() : "");
      }
    }
    out.push_back(std::move(s));
  }
  return out;
}

std::vector<TrainingSequence> ListVideos(const fs::path& dir, const std::string& calibration) {
  if (calibration.empty()) {
    throw OptionError("TrainingSequences.calibration",
                      "the video layout needs the camera's calibration file");
  }
  const Camera camera = LoadCamera(calibration);
  auto sequence_of_images = [&](const fs::path& folder, std::vector<std::string> images) {
    TrainingSequence s;
    s.name = folder == dir ? folder.filename().string() : folder.lexically_relative(dir).string();
    s.images = std::move(images);
    const cv::Mat first = ReadImageFile(s.images.front(), cv::IMREAD_COLOR);
    CheckCalibrationSize(camera.params(), first.size(), s.images.front(), calibration);
    s.camera = camera.params();
    s.camera_source = calibration;
    s.frames = static_cast<int>(s.images.size());
    return s;
  };
  std::vector<TrainingSequence> out;
  for (const fs::path& p : SortedEntries(dir)) {
    if (fs::is_regular_file(p) && HasVideoExtension(p)) {
      const VideoInfo info = ReadVideoInfo(p);
      CheckCalibrationSize(camera.params(), info.size, p.string(), calibration);
      TrainingSequence s;
      s.name = p.filename().string();
      s.video = p.string();
      s.camera = camera.params();
      s.camera_source = calibration;
      s.frames = info.frames;
      out.push_back(std::move(s));
    } else if (fs::is_directory(p)) {
      std::vector<std::string> images = FrameImages(p);
      if (!images.empty()) out.push_back(sequence_of_images(p, std::move(images)));
    }
  }
  std::vector<std::string> own = FrameImages(dir);
  if (!own.empty()) out.push_back(sequence_of_images(dir, std::move(own)));
  return out;
}

// A split file's lines, as (line number, sequence, frame, side).
struct SplitLine {
  int line = 0;
  std::string sequence, side;
  int frame = 0;
};

std::vector<SplitLine> ReadSplitFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "split file not found");
  std::vector<SplitLine> lines;
  std::string text;
  for (int n = 1; std::getline(in, text); ++n) {
    std::istringstream fields(text);
    SplitLine l;
    l.line = n;
    if (!(fields >> l.sequence)) continue;  // a blank line
    std::string frame;
    if (!(fields >> frame)) {
      throw InputError(path + ":" + std::to_string(n), "expected '<sequence> <frame> [l]'");
    }
    try {
      size_t used = 0;
      l.frame = std::stoi(frame, &used);
      if (used != frame.size()) throw std::invalid_argument(frame);
    } catch (const std::exception&) {
      throw InputError(path + ":" + std::to_string(n), "frame '" + frame + "' is not an integer");
    }
    fields >> l.side;
    lines.push_back(l);
  }
  return lines;
}

// SCARED's "dataset3/keyframe4" for the release's "dataset_3/keyframe_4".
std::string ScaredReleaseName(const std::string& name) {
  std::string out;
  for (size_t i = 0; i < name.size(); ++i) {
    out += name[i];
    const bool word_ends = std::isalpha(static_cast<unsigned char>(name[i])) &&
                           i + 1 < name.size() &&
                           std::isdigit(static_cast<unsigned char>(name[i + 1]));
    if (word_ends) out += '_';
  }
  return out;
}

// Why a split file's sequence name is not in the data, with the name it was likely meant to be
// (a video's name without its extension, a typo) and the names there are (the first few).
std::string UnknownSequenceMessage(const std::string& name,
                                   const std::vector<TrainingSequence>& sequences) {
  std::vector<std::string> names;
  for (const TrainingSequence& s : sequences) names.push_back(s.name);
  std::string message = "no sequence '" + name + "' in the data";
  const std::string nearest = NearestName(name, names);
  if (!nearest.empty()) message += "; did you mean '" + nearest + "'?";
  const size_t shown = std::min<size_t>(names.size(), 4);
  message += " (" + std::to_string(names.size()) + " sequence" + (names.size() == 1 ? "" : "s");
  for (size_t i = 0; i < shown; ++i) message += (i ? ", " : ": ") + names[i];
  if (names.size() > shown) message += ", ...";
  return message + ")";
}

std::vector<FrameRef> TargetsOfSplitFile(const std::string& path, TrainingLayout layout,
                                         const std::vector<TrainingSequence>& sequences,
                                         bool need_neighbours) {
  std::map<std::string, int> index;
  for (int i = 0; i < static_cast<int>(sequences.size()); ++i) index[sequences[i].name] = i;
  std::vector<FrameRef> refs;
  for (const SplitLine& l : ReadSplitFile(path)) {
    const std::string where = path + ":" + std::to_string(l.line);
    if (!l.side.empty() && l.side != "l" && l.side != "2") {
      throw InputError(where, "side '" + l.side + "': only the left image (l) is trained on");
    }
    auto it = index.find(l.sequence);
    if (it == index.end() && layout == TrainingLayout::kScared)
      it = index.find(ScaredReleaseName(l.sequence));
    if (it == index.end()) throw InputError(where, UnknownSequenceMessage(l.sequence, sequences));
    const int frame = layout == TrainingLayout::kScared ? l.frame - 1 : l.frame;
    const int frames = sequences[it->second].frames;
    const int first = need_neighbours ? 1 : 0, last = need_neighbours ? frames - 2 : frames - 1;
    if (frame < first || frame > last) {
      throw InputError(where, "frame " + std::to_string(l.frame) + " is outside " + l.sequence +
                                  (need_neighbours ? " or lacks a neighbour" : "") + " (" +
                                  std::to_string(frames) + " frames)");
    }
    refs.push_back({it->second, frame});
  }
  if (refs.empty()) throw InputError(path, "the split file lists no frame");
  return refs;
}

void SplitByFraction(const std::vector<TrainingSequence>& sequences, double val_fraction,
                     TrainingSplit& split) {
  for (int s = 0; s < static_cast<int>(sequences.size()); ++s) {
    const int n = sequences[s].frames;
    int held_out = static_cast<int>(std::ceil(val_fraction * n));
    if (val_fraction > 0 && n >= 6) held_out = std::max(held_out, 3);
    held_out = std::min(held_out, n);
    const int train_end = n - held_out;  // frames [0, train_end) train, the rest validation
    for (int f = 1; f + 1 < train_end; ++f) split.train.push_back({s, f});
    for (int f = train_end; f < n; ++f) split.val.push_back({s, f});
    for (int f = train_end + 1; f + 1 < n; ++f) split.val_targets.push_back({s, f});
  }
}

}  // namespace

std::string ToString(TrainingLayout layout) {
  switch (layout) {
    case TrainingLayout::kSynth:
      return "synth";
    case TrainingLayout::kScared:
      return "scared";
    case TrainingLayout::kHamlyn:
      return "hamlyn";
    case TrainingLayout::kVideo:
      return "video";
  }
  return "?";
}

TrainingLayout ParseTrainingLayout(const std::string& name, const std::string& what) {
  for (TrainingLayout l : {TrainingLayout::kSynth, TrainingLayout::kScared, TrainingLayout::kHamlyn,
                           TrainingLayout::kVideo}) {
    if (name == ToString(l)) return l;
  }
  throw OptionError(what, "unknown layout '" + name + "' (synth, scared, hamlyn or video)");
}

std::vector<TrainingSequence> ListTrainingSequences(const std::string& dir, TrainingLayout layout,
                                                    const std::string& calibration) {
  if (!fs::is_directory(dir)) throw InputError(dir, "dataset folder not found");
  std::vector<TrainingSequence> sequences;
  switch (layout) {
    case TrainingLayout::kSynth:
      sequences = ListSynth(dir);
      break;
    case TrainingLayout::kScared:
      sequences = ListScared(dir);
      break;
    case TrainingLayout::kHamlyn:
      sequences = ListHamlyn(dir);
      break;
    case TrainingLayout::kVideo:
      sequences = ListVideos(dir, calibration);
      break;
  }
  if (sequences.empty()) {
    const char* expected[] = {
        "splits.json naming sequence folders",
        "dataset_*/keyframe_*/ with endoscope_calibration.yaml and data/rgb.mp4",
        "rectified*/ with intrinsics.txt and image01/ or color/",
        "video files or folders of images"};
    throw InputError(dir, "no sequence in the " + ToString(layout) + " layout (expected " +
                              expected[static_cast<int>(layout)] + ")");
  }
  std::sort(sequences.begin(), sequences.end(),
            [](const TrainingSequence& a, const TrainingSequence& b) { return a.name < b.name; });
  return sequences;
}

namespace {

// A per-frame file (depth, labels) must be of its frames' size; throws InputError naming it.
void CheckFrameSize(const cv::Mat& m, const TrainingSequence& s, const std::string& path) {
  if (m.cols != s.camera.width || m.rows != s.camera.height) {
    throw InputError(path, "is " + std::to_string(m.cols) + "x" + std::to_string(m.rows) +
                               ", its frames " + std::to_string(s.camera.width) + "x" +
                               std::to_string(s.camera.height));
  }
}

}  // namespace

cv::Mat ReadTrainingDepth(const TrainingSequence& s, int frame) {
  if (s.depth_format == DepthFileFormat::kNone || frame < 0 ||
      frame >= static_cast<int>(s.depths.size()) || s.depths[frame].empty()) {
    return {};
  }
  const std::string& path = s.depths[frame];
  cv::Mat raw = ReadImageFile(path, cv::IMREAD_UNCHANGED), depth;
  switch (s.depth_format) {
    case DepthFileFormat::kFloatTiffMm:
      if (raw.type() != CV_32F) throw InputError(path, "expected float32 depth in mm");
      depth = raw;
      break;
    case DepthFileFormat::kUint16PngMm:
      if (raw.type() != CV_16U) throw InputError(path, "expected a 16-bit depth PNG (mm)");
      raw.convertTo(depth, CV_32F);
      break;
    case DepthFileFormat::kScaredPoints:
      depth = datasets_internal::DepthFromPointMap(raw, path);
      break;
    case DepthFileFormat::kScaredPointsTop:
      if (raw.rows != 2 * s.camera.height) {
        throw InputError(path, "expected the left points on top of the right (" +
                                   std::to_string(s.camera.width) + "x" +
                                   std::to_string(2 * s.camera.height) + ")");
      }
      depth = datasets_internal::DepthFromPointMap(
          raw(cv::Rect(0, 0, raw.cols, s.camera.height)).clone(), path);
      break;
    case DepthFileFormat::kNone:
      break;
  }
  CheckFrameSize(depth, s, path);
  return depth;
}

cv::Mat ReadTrainingLabels(const TrainingSequence& s, int frame) {
  if (frame < 0 || frame >= static_cast<int>(s.labels.size()) || s.labels[frame].empty()) {
    return {};
  }
  const std::string& path = s.labels[frame];
  const cv::Mat labels = ReadImageFile(path, cv::IMREAD_UNCHANGED);
  if (labels.type() != CV_8UC1) throw InputError(path, "expected an 8-bit label image");
  CheckFrameSize(labels, s, path);
  return labels;
}

std::optional<Eigen::Matrix4d> ReadTrainingPose(const TrainingSequence& s, int frame) {
  if (frame < 0 || frame >= static_cast<int>(s.poses.size()) || s.poses[frame].empty()) {
    return std::nullopt;
  }
  const std::string& path = s.poses[frame];
  std::ifstream in(path);
  if (!in) throw InputError(path, "cannot read the frame's truth");
  const nlohmann::json json = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (json.is_discarded()) throw InputError(path, "is not JSON");
  const auto it = json.find("world_from_cam");
  if (it == json.end()) return std::nullopt;  // a frame without a camera pose
  if (!it->is_array() || it->size() != 16) {
    throw InputError(path, "world_from_cam must be 16 numbers (4x4, row-major)");
  }
  Eigen::Matrix4d m;
  for (int i = 0; i < 16; ++i) {
    if (!(*it)[i].is_number()) throw InputError(path, "world_from_cam must be 16 numbers");
    m(i / 4, i % 4) = (*it)[i].get<double>();
  }
  const Eigen::Matrix3d R = m.topLeftCorner<3, 3>();
  const bool rigid =
      (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-6 &&
      R.determinant() > 0 && m.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1));
  if (!rigid) throw InputError(path, "world_from_cam is not a rigid transform");
  return m;
}

void TrainingSplitOptions::Check() const {
  if (!(val_fraction >= 0 && val_fraction < 1))
    throw OptionError("TrainingSplitOptions.val_fraction", "must be in [0, 1)");
  if (!val_file.empty() && train_file.empty())
    throw OptionError("TrainingSplitOptions.val_file", "needs a training split file as well");
}

TrainingSplit SplitTrainingFrames(const std::string& dir, TrainingLayout layout,
                                  const std::vector<TrainingSequence>& sequences,
                                  const TrainingSplitOptions& options) {
  options.Check();
  TrainingSplit split;
  if (!options.train_file.empty()) {
    split.train = TargetsOfSplitFile(options.train_file, layout, sequences, true);
    if (!options.val_file.empty())
      split.val = TargetsOfSplitFile(options.val_file, layout, sequences, false);
    for (const FrameRef& v : split.val) {
      if (v.frame >= 1 && v.frame + 1 < sequences[v.sequence].frames)
        split.val_targets.push_back(v);
    }
    return split;
  }
  if (layout != TrainingLayout::kSynth) {
    SplitByFraction(sequences, options.val_fraction, split);
    return split;
  }
  std::map<std::string, int> index;
  for (int i = 0; i < static_cast<int>(sequences.size()); ++i) index[sequences[i].name] = i;
  for (const std::string& name : ReadSplit(dir, "train")) {
    const int s = index.at(name);
    for (int f = 1; f + 1 < sequences[s].frames; ++f) split.train.push_back({s, f});
  }
  for (const std::string& name : ReadSplit(dir, "val")) {
    const int s = index.at(name);
    for (int f = 0; f < sequences[s].frames; ++f) split.val.push_back({s, f});
    for (int f = 1; f + 1 < sequences[s].frames; ++f) split.val_targets.push_back({s, f});
  }
  return split;
}

}  // namespace endoscale
