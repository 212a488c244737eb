#include "endoscale/synth/synth_dataset.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>

#include "endoscale/core/calibration_io.h"
#include "endoscale/core/errors.h"
#include "endoscale/core/timing.h"
#include "endoscale/io/files.h"
#include "endoscale/io/output_folder.h"
#include "endoscale/io/video_codec.h"
#include "endoscale/record/frame_record.h"

namespace endoscale {
void SynthDatasetOptions::Check() const {
  if (out_dir.empty())
    throw OptionError("SynthDatasetOptions.out_dir", "an output directory is required");
  if (sequences < 1 || sequences > 10000)
    throw OptionError("SynthDatasetOptions.sequences", "must be in [1, 10000]");
  if (frames < 1 || frames > 1000000)
    throw OptionError("SynthDatasetOptions.frames", "must be in [1, 1000000]");
  if (!(val_fraction >= 0 && test_fraction >= 0 && val_fraction + test_fraction < 1)) {
    throw InputError("splits", "val and test fractions must be >= 0 and sum to less than 1");
  }
  sequence.Check();
  render.Check();
}

uint64_t SequenceSeed(uint64_t seed, int index) {
  // splitmix64 of (seed, index): neighbouring seeds give unrelated sequences.
  uint64_t z = seed * 0x9E3779B97F4A7C15ULL + static_cast<uint64_t>(index) + 0x632BE59BD9B4E019ULL;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

std::string FrameTruthJson(const SynthFrameState& state) {
  FrameTruthRecord record;
  for (const SynthInstrument& instrument : state.instruments) {
    TrueInstrumentRecord truth;
    truth.id = instrument.id;
    truth.tip_mm = instrument.tip_cam;
    truth.axis_direction = instrument.axis_direction_cam;
    truth.radius_mm = instrument.radius_mm;
    truth.roll_rad = instrument.roll_rad;
    truth.jaw_opening_rad = instrument.jaw_opening_rad;
    record.instruments.push_back(truth);
  }
  record.world_from_cam = state.world_from_cam.matrix();
  return RecordText(record);
}

namespace {

// The options that decide what the frames look like, so that a dataset says how it was made
// (what `synth` was asked for, beside the seed).
nlohmann::json RenderedWithJson(const SynthDatasetOptions& o) {
  const SynthSequenceOptions& s = o.sequence;
  const char* distortion = s.distortion == SynthDistortion::kNone     ? "none"
                           : s.distortion == SynthDistortion::kRandom ? "random"
                                                                      : "fixed";
  nlohmann::json j = {{"width", s.width},
                      {"height", s.height},
                      {"radius_mm", s.radius_mm},
                      {"instruments", {s.min_instruments, s.max_instruments}},
                      {"focal_fraction_of_width", {s.focal_min, s.focal_max}},
                      {"distortion", distortion},
                      {"smoke_probability", s.smoke_probability},
                      {"field_stop_probability", s.field_stop_probability},
                      {"motion_blur_probability", s.motion_blur_probability},
                      {"camera_motion", ToString(s.camera_motion)},
                      {"look", s.look == SynthLook::kSurgical ? "surgical" : "classic"},
                      {"max_tubes", s.max_tubes},
                      {"camera_speed", s.camera_speed},
                      {"instrument_speed", s.instrument_speed},
                      {"noise", o.render.noise},
                      {"codec", o.h264 ? "h264" : "none"}};
  if (s.distortion == SynthDistortion::kFixed)
    j["distortion_coefficients"] = s.distortion_coefficients;
  return j;
}

}  // namespace

SynthDatasetSummary WriteSynthDataset(const SynthDatasetOptions& options,
                                      const std::function<void(int, int)>& progress) {
  options.Check();
  namespace fs = std::filesystem;
  std::error_code error;
  PrepareOutputFolder(options.out_dir, "synth", {}, options.overwrite);

  SynthDatasetSummary summary;
  const int S = options.sequences;
  int n_test = static_cast<int>(std::lround(S * options.test_fraction));
  int n_val = static_cast<int>(std::lround(S * options.val_fraction));
  if (S >= 3) {
    n_test = std::max(n_test, options.test_fraction > 0 ? 1 : 0);
    n_val = std::max(n_val, options.val_fraction > 0 ? 1 : 0);
  }
  const int total = S * options.frames;
  double render_ms = 0, write_ms = 0;
  for (int s = 0; s < S; ++s) {
    const std::string name = SequenceName(s);
    (s >= S - n_test           ? summary.test
     : s >= S - n_test - n_val ? summary.val
                               : summary.train)
        .push_back(name);
    const fs::path dir = fs::path(options.out_dir) / name;
    fs::create_directories(dir, error);
    if (error) throw InputError(dir.string(), "cannot create the directory: " + error.message());
    const SynthSequence sequence(options.sequence, SequenceSeed(options.seed, s));
    const EndoscopeRenderer renderer(sequence, options.render);
    SaveCamera(sequence.camera(), (dir / "camera.yaml").string());
    std::vector<cv::Mat> images;  // h264: the sequence's images, written after the codec
    for (int f = 0; f < options.frames; ++f) {
      auto start = std::chrono::steady_clock::now();
      const RenderedFrame frame = renderer.Render(f);
      render_ms += MsSince(start);
      start = std::chrono::steady_clock::now();
      const std::string stem = (dir / FrameStem(f)).string();
      if (!frame.image.empty()) {
        if (options.h264) {
          images.push_back(frame.image);
        } else {
          WriteImageAtomic(stem + ".png", frame.image);
        }
      }
      WriteImageAtomic(stem + ".depth.tiff", frame.depth_mm);
      WriteImageAtomic(stem + ".mask.png", frame.labels);
      WriteImageAtomic(stem + ".instances.png", frame.instance_ids);
      WriteFileAtomic(stem + ".json", FrameTruthJson(sequence.State(f)));
      write_ms += MsSince(start);
      ++summary.frames_written;
      if (progress) progress(summary.frames_written, total);
    }
    if (!images.empty()) {
      const auto start = std::chrono::steady_clock::now();
      ThroughH264(images, (dir / "through_h264.mp4").string());
      for (int f = 0; f < options.frames; ++f)
        WriteImageAtomic((dir / FrameStem(f)).string() + ".png", images[f]);
      write_ms += MsSince(start);
    }
  }
  nlohmann::json splits = {{"train", summary.train}, {"val", summary.val},
                           {"test", summary.test},   {"frames_per_sequence", options.frames},
                           {"seed", options.seed},   {"rendered_with", RenderedWithJson(options)}};
  WriteFileAtomic((fs::path(options.out_dir) / "splits.json").string(), splits.dump(1) + "\n");
  summary.render_ms_per_frame = render_ms / summary.frames_written;
  summary.write_ms_per_frame = write_ms / summary.frames_written;
  return summary;
}

std::string WriteSmallSynthDataset(const std::string& out_dir, int sequences, int frames, int width,
                                   int height, int instruments, bool distortion) {
  std::error_code ignored;
  std::filesystem::remove_all(out_dir, ignored);
  SynthDatasetOptions o;
  o.out_dir = out_dir;
  o.sequences = sequences;
  o.frames = frames;
  o.sequence.width = width;
  o.sequence.height = height;
  o.sequence.min_instruments = o.sequence.max_instruments = instruments;
  if (!distortion) o.sequence.distortion = SynthDistortion::kNone;
  WriteSynthDataset(o);
  return out_dir;
}

}  // namespace endoscale
