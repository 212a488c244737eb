#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "endoscale/synth/endoscope_renderer.h"
#include "endoscale/synth/synth_sequence.h"

namespace endoscale {

// A synthetic dataset on disk, the layout every other command reads:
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
// Sequences are named seq_000, seq_001, ...; sequence k's seed is derived from (seed, k), so a
// dataset is the same, byte for byte, for the same options and seed.
struct SynthDatasetOptions {
  std::string out_dir;
  int sequences = 4;
  int frames = 30;  // per sequence
  uint64_t seed = 1;
  // Write into a non-empty folder that synth did not write (io/output_folder.h).
  bool overwrite = false;
  double val_fraction = 0.15, test_fraction = 0.15;  // of the sequences, at least 1 each from 3 up
  SynthSequenceOptions sequence;
  EndoscopeRenderOptions render;
  void Check() const;  // throws InputError naming the field
};

struct SynthDatasetSummary {
  int frames_written = 0;
  double render_ms_per_frame = 0;  // mean
  double write_ms_per_frame = 0;   // mean, encoding and writing the files
  std::vector<std::string> train, val, test;
};

// Renders and writes the dataset; `progress(done, total)` after every frame. Files are written
// atomically; an existing dataset in out_dir is overwritten. Throws InputError for bad options
// or an unwritable directory.
SynthDatasetSummary WriteSynthDataset(const SynthDatasetOptions& options,
                                      const std::function<void(int, int)>& progress = {});

// The seed of sequence `index` of a dataset seeded `seed`.
uint64_t SequenceSeed(uint64_t seed, int index);

// The per-frame record of the layout above, as JSON text.
std::string FrameTruthJson(const SynthFrameState& state);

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
