#pragma once

// The sequences a depth training reads, from the layouts users have: the project's own (synth),
// SCARED, Hamlyn, or a folder of videos and frame folders with one calibration; and the split of
// their frames into training targets and held-out validation frames. No decoding here beyond
// what listing needs (an image's or a video's size): train/ loads the frames it needs.

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <string>
#include <vector>

#include "endoscale/core/camera.h"

namespace endoscale {

enum class TrainingLayout {
  kSynth,   // endoscale synth's layout: splits.json, <sequence>/camera.yaml, NNNNNN.png
  kScared,  // SCARED: dataset_<d>/keyframe_<k>/data/rgb.mp4 (left image on top of the right)
  kHamlyn,  // Hamlyn rectified: rectified<NN>/image01/ (or color/) with intrinsics.txt
  kVideo,   // any folder of videos and of frame folders, with one calibration file
};

// "synth", "scared", "hamlyn", "video".
std::string ToString(TrainingLayout layout);
// Parses those names; throws OptionError naming `what` for another.
TrainingLayout ParseTrainingLayout(const std::string& name, const std::string& what);

// How a sequence's ground-truth depth files are stored (validation only).
enum class DepthFileFormat {
  kNone,            // no ground truth
  kFloatTiffMm,     // synth: float32 z in mm, 0 unknown
  kUint16PngMm,     // Hamlyn: 16-bit z in mm, 0 unknown
  kScaredPoints,    // SCARED keyframe left_depth_map.tiff: (x, y, z) in mm per pixel
  kScaredPointsTop  // SCARED scene_points: the same, the left camera's on top of the right's
};

// One sequence of frames in time order, with the camera that took them.
struct TrainingSequence {
  std::string name;     // as split files name it: "seq_003", "dataset_1/keyframe_2", "rectified01"
  CameraParams camera;  // at the frames' size (SCARED: the left image's)
  std::string camera_source;        // the calibration file it came from
  std::string video;                // a video file, or empty: `images` are the frames
  bool stacked_stereo = false;      // SCARED: the left image is the top half of each frame
  std::vector<std::string> images;  // image files in time order (when no video)
  int frames = 0;                   // frame count (a video's: counted by decoding it)
  DepthFileFormat depth_format = DepthFileFormat::kNone;
  std::vector<std::string> depths;  // per frame (index = frame), "" where none; or empty
  // Per frame, the file that holds the camera's true pose, "" where none; or empty (synth only:
  // NNNNNN.json's world_from_cam; for a supervised pose term and the pose validation).
  std::vector<std::string> poses;
  // Per frame, its part labels (synth only: NNNNNN.mask.png, 0 tissue, 1 shaft, 2 wrist, 3 jaws),
  // "" where none; or empty. For the validation's shaft bias.
  std::vector<std::string> labels;
};

// The sequences of `dir` in `layout`, sorted by name. `calibration` is the camera file of the
// video layout (OpenCV YAML as `run` reads it; its size must be the frames'), ignored elsewhere.
//   synth:  every sequence that splits.json names, frames NNNNNN.png, depth NNNNNN.depth.tiff;
//   scared: each keyframe folder with endoscope_calibration.yaml (M1 / D1) and data/rgb.mp4; its
//           per-frame data/scene_points/scene_points<NNNNNN>.tiff are the ground truth when there;
//           and, where the folder has Left_Image.png with left_depth_map.tiff, the keyframe as a
//           sequence of one frame ("dataset_1/keyframe_1/keyframe"): validation only, since it
//           has no neighbours;
//   hamlyn: each rectified<NN>/ with intrinsics.txt (3x3 or 3x4 K), frames image01/ or color/,
//           depth depth01/ or depth/ of the same stem (16-bit mm);
//   video:  each video file (mp4, avi, mkv, mov, m4v, webm) in `dir` and each subfolder holding
//           images; or `dir` itself when it holds images. Named by file or folder name.
// Throws InputError naming the folder or file when there is no sequence, a calibration is
// missing or malformed, or a calibration's size is not its frames'.
std::vector<TrainingSequence> ListTrainingSequences(const std::string& dir, TrainingLayout layout,
                                                    const std::string& calibration = "");

// The ground-truth depth of `frame` of `sequence` at the frames' size: CV_32F z in mm, 0 where
// unknown (SCARED: the top half of its points' z). Empty when the frame has none. Throws
// InputError naming the file when it cannot be read or is not of its format or size.
cv::Mat ReadTrainingDepth(const TrainingSequence& sequence, int frame);

// The part labels of `frame` at the frames' size (CV_8U, PartLabel values); empty when the
// frame has none. Throws InputError naming the file when it cannot be read or is not an 8-bit
// single-channel image of the frames' size.
cv::Mat ReadTrainingLabels(const TrainingSequence& sequence, int frame);

// The true pose of `frame`'s camera, world_from_cam (rotation, translation in mm), from its
// synth NNNNNN.json; nullopt when the sequence has none for it. Throws InputError naming the
// file when it cannot be read, is not JSON or its world_from_cam is not 16 numbers of a rigid
// transform (rotation orthonormal to 1e-6, last row 0 0 0 1).
std::optional<Eigen::Matrix4d> ReadTrainingPose(const TrainingSequence& sequence, int frame);

// A frame of one of the listed sequences.
struct FrameRef {
  int sequence = 0, frame = 0;
  bool operator==(const FrameRef& o) const { return sequence == o.sequence && frame == o.frame; }
};

// Training targets (each with frames t - 1 and t + 1 of its sequence, which must exist),
// validation frames (depth metrics where they have ground truth), and the validation targets of
// the held-out photometric error (validation frames whose neighbours t - 1 and t + 1 are held
// out too; with split files, whose neighbours exist).
struct TrainingSplit {
  std::vector<FrameRef> train, val, val_targets;
};

struct TrainingSplitOptions {
  // Split files, one target per line: "<sequence> <frame> [l]" separated by spaces or tabs, as
  // AF-SfMLearner's (Shao et al. 2022) splits/endovis/*_files.txt. <sequence> is a listed
  // sequence's name; SCARED's "dataset3/keyframe4" also names "dataset_3/keyframe_4". <frame>
  // is the frame's index in its sequence, except in the SCARED layout, where it is the 1-based
  // number of the frame files AF-SfMLearner extracts from rgb.mp4 (frame N is video frame N - 1).
  // Only the left image ("l", or no side) is read.
  std::string train_file, val_file;
  // Without split files (and not synth, which has splits.json): the last val_fraction of each
  // sequence's frames (at least 3 when it has 6 or more) are held out for validation.
  double val_fraction = 0.1;
  void Check() const;  // throws OptionError naming the field
};

// The split of `sequences` (listed from `dir` in `layout`). synth: splits.json's "train"
// sequences give the targets, "val" the validation frames, unless split files are given. Throws
// InputError naming the split file and line for a malformed line, an unknown sequence, a frame
// outside its sequence, a target without both neighbours or a right-image ("r") entry.
TrainingSplit SplitTrainingFrames(const std::string& dir, TrainingLayout layout,
                                  const std::vector<TrainingSequence>& sequences,
                                  const TrainingSplitOptions& options);

}  // namespace endoscale
