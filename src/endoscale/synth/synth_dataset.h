#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "endoscale/datasets/synth_layout.h"
#include "endoscale/synth/endoscope_renderer.h"
#include "endoscale/synth/synth_sequence.h"

namespace endoscale {

// Renders a synthetic dataset in the layout of datasets/synth_layout.h.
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
  // Pass each sequence's images through H.264 before they are written (io/video_codec.h), as a
  // recording's are; the ground truth is the render's.
  bool h264 = false;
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

// A small dataset for tests and examples (synthetic data as library code): `sequences` of
// `frames` frames of `size` (pixels), `instruments` tools in each (1..3), without lens
// distortion unless `distortion`, seed 1, written into `out_dir` (emptied first: it must be a
// scratch folder). Returns out_dir. Throws as WriteSynthDataset.
std::string WriteSmallSynthDataset(const std::string& out_dir, int sequences, int frames, int width,
                                   int height, int instruments, bool distortion = false);

// The per-frame record of the layout above, as JSON text.
std::string FrameTruthJson(const SynthFrameState& state);

}  // namespace endoscale
