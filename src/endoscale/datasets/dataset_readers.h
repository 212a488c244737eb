#pragma once

// Readers of real endoscopy datasets' layouts, converting them to the project's own layout
// (datasets/synth_layout.h: <sequence>/camera.yaml, NNNNNN.png, NNNNNN.depth.tiff in mm with 0
// unknown), which `run` and `eval` read. Ground truth stays in the frame of the image it belongs
// to (SCARED's left image, unrectified; Hamlyn's rectified left image).

#include <string>
#include <vector>

namespace endoscale {

enum class DatasetLayout {
  kSynth,   // endoscale synth's layout (splits.json)
  kScared,  // SCARED: dataset_<d>/keyframe_<k>/ folders
  kHamlyn,  // Hamlyn rectified: rectified<NN>/ folders
};

// "synth", "scared", "hamlyn".
std::string ToString(DatasetLayout layout);
// Parses those names; throws InputError naming `what` for another.
DatasetLayout ParseDatasetLayout(const std::string& name, const std::string& what);

// Which layout `dir` holds: splits.json -> synth; a dataset_*/keyframe_* folder with an
// endoscope_calibration.yaml -> SCARED; a rectified* folder with intrinsics.txt -> Hamlyn.
// Throws InputError naming the folder when it is none of them.
DatasetLayout DetectDatasetLayout(const std::string& dir);

struct ConvertOptions {
  int max_frames_per_sequence = 0;  // 0: every frame
  int every = 1;                    // keep every n-th frame of a sequence
  void Check() const;               // throws InputError naming the field
  // Whether frame `index` of a sequence is kept when `kept` frames of it already are.
  bool Keeps(int index, int kept) const;
};

struct ConvertedDataset {
  std::string root;                    // the converted dataset (holds the sequence folders)
  std::vector<std::string> sequences;  // folder names under root
  int frames = 0;
};

// SCARED (Allan et al. 2021), per keyframe folder <d>/<k> (dataset_1/keyframe_1):
//   endoscope_calibration.yaml  OpenCV FileStorage with the left camera in M1 / D1 (the image
//                               size is taken from the image);
//   Left_Image.png + left_depth_map.tiff: the keyframe; the TIFF holds 3 float channels, the
//                               3D point (mm, left camera) of each pixel, 0 where unknown;
//   data/rgb.mp4 + data/scene_points/scene_points<NNNNNN>.tiff: the video (left image on top of
//                               the right) and its per-frame points, left on top of right.
// Writes out_dir/<d>_<k>/ (the keyframe, frame 000000) and, when the video and its points are
// there, out_dir/<d>_<k>_video/ (frame i of the video as NNNNNN, with the top half of its
// points); depth is the points' z (the channel that is positive wherever a point is known, as
// z is in front of the camera). Throws InputError naming the file for a missing calibration or
// image, an unreadable TIFF or one whose size is not the image's.
ConvertedDataset ConvertScared(const std::string& dir, const std::string& out_dir,
                               const ConvertOptions& options = {});

// Hamlyn rectified sequences (Recasens et al. 2021's release), per folder rectified<NN>/:
//   intrinsics.txt   the rectified left camera K, 3x3 (or 3x4: its first three columns);
//   image01/ or color/  left images (.png / .jpg);  depth01/ or depth/  16-bit PNG depth in mm
//   of the same stems (0 unknown).
// Writes out_dir/rectified<NN>/ with a pinhole camera.yaml, image i of the sorted images (that
// has a depth map) as frame NNNNNN = i. Throws InputError naming the file
// for a missing or malformed intrinsics.txt, a missing folder or a depth map that is not 16-bit.
ConvertedDataset ConvertHamlyn(const std::string& dir, const std::string& out_dir,
                               const ConvertOptions& options = {});

}  // namespace endoscale
