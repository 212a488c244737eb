#pragma once

// The project's dataset layout (what `endoscale synth` writes, what `eval`, `train` and the
// dataset converters read), and its readers. No renderer needed to list a dataset.

#include <string>
#include <vector>

namespace endoscale {

// A dataset on disk:
//   OUT/splits.json                     {"train": [...], "val": [...], "test": [...], ...}
//   OUT/<sequence>/camera.yaml          OpenCV FileStorage: camera_matrix, distortion_coefficients,
//                                       image_width, image_height
//   OUT/<sequence>/NNNNNN.png           image (BGR)
//   OUT/<sequence>/NNNNNN.depth.tiff    float32 depth z, mm (0: nothing seen)
//   OUT/<sequence>/NNNNNN.mask.png      labels: 0 tissue, 1 shaft, 2 wrist, 3 jaws
//   OUT/<sequence>/NNNNNN.instances.png instrument id + 1 per pixel, 0 tissue
//   OUT/<sequence>/NNNNNN.json          {"instruments": [{"id", "tip_mm", "axis_direction",
//                                        "radius_mm", "roll_rad", "jaw_opening_rad"}],
//                                        "world_from_cam": 4x4 row-major}, camera frame of
//                                        docs/DESIGN.md
// Sequences are named seq_000, seq_001, ... (synth: sequence k's seed is derived from (seed, k),
// so a dataset is the same, byte for byte, for the same options and seed).

// The frame file stem: 6 digits, zero-padded ("000042").
std::string FrameStem(int frame);

// The folder name of sequence `index`: "seq_000", "seq_001", ...
std::string SequenceName(int index);

// Readers of the layout, for the commands that consume a dataset.
// The sequence names of `split` ("train", "val", "test") in dataset_dir/splits.json; empty
// when the split is absent. Throws InputError naming the file when it is missing or not JSON.
std::vector<std::string> ReadSplit(const std::string& dataset_dir, const std::string& split);
// The frame stems of a sequence folder (its NNNNNN.png images), sorted: "000000", "000001",
// ...; a stem's files are <folder>/<stem>.png, .mask.png, .depth.tiff, ... Throws InputError
// when the folder does not exist.
std::vector<std::string> SequenceFrameStems(const std::string& sequence_dir);

}  // namespace endoscale
