#include "endoscale/run/run_pipeline.h"

#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <iomanip>
#include <memory>
#include <nlohmann/json.hpp>
#include <ostream>
#include <vector>

#include "endoscale/core/calibration_io.h"
#include "endoscale/core/errors.h"
#include "endoscale/core/models.h"
#include "endoscale/core/ordered_worker.h"
#include "endoscale/core/progress.h"
#include "endoscale/core/timing.h"
#include "endoscale/io/output_folder.h"
#include "endoscale/run/frame_inputs.h"
#include "endoscale/run/frame_source.h"
#include "endoscale/run/frame_step.h"
#include "endoscale/run/frame_writer.h"
#include "endoscale/run/run_settings.h"
#include "endoscale/run/run_summary.h"

namespace endoscale {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

void RunOptions::Check() const {
  if (input.empty()) throw OptionError("RunOptions.input", "is required");
  if (camera_path.empty())
    throw OptionError("RunOptions.camera_path", "is required (the calibration file)");
  if (output_dir.empty()) throw OptionError("RunOptions.output_dir", "is required");
  if (start < 0) throw OptionError("RunOptions.start", "must be >= 0");
  if (end >= 0 && end <= start)
    throw OptionError("RunOptions.end", "must be greater than the start frame");
  if (every < 1) throw OptionError("RunOptions.every", "must be >= 1");
  if (ply_stride < 1) throw OptionError("RunOptions.ply_stride", "must be >= 1");
  CheckProcessing();
}

void RunOptions::CheckProcessing() const {
  // The depth network's device is the run's: the lite segmenter runs there too (FrameStep). Its
  // own, set apart from the default and from the run's, would be ignored without a word.
  if (const char* name = "RunOptions.segmenter.device";
      segmenter.device != SegmenterOptions{}.device && segmenter.device != model.device) {
    throw OptionError(name,
                      "is replaced by RunOptions.model.device in a run (one device for the depth "
                      "network and the segmenter): set that instead");
  }
  if (mask.empty()) segmenter.Check();
  field_stop.Check();
  // The run's field stop options replace the segmenter's and the pose's (FrameStep): their own,
  // set apart from the defaults and from field_stop, would be ignored without a word.
  const auto replaced = [this](const FieldStopOptions& own, const char* name) {
    if (own != FieldStopOptions{} && own != field_stop) {
      throw OptionError(name,
                        "is replaced by RunOptions.field_stop in a run (one field stop for "
                        "the segmenter, the pose and the depth): set that instead");
    }
  };
  replaced(segmenter.field_stop, "RunOptions.segmenter.field_stop");
  replaced(frame.pose.field_stop, "RunOptions.frame.pose.field_stop");
  if (relative_depth.empty() && weights.empty() && ShippedDepthWeights().empty()) {
    throw OptionError("RunOptions.weights",
                      "no depth model: the shipped one (models/monodepth2_synth) was not found; "
                      "set ENDOSCALE_MODELS_DIR, give the network's weights, or relative depth "
                      "maps from another network");
  }
  if (!(max_depth_mm > 0)) throw OptionError("RunOptions.max_depth_mm", "must be > 0");
  if (relative_depth.empty()) depth.Check();  // the network's sizes, before any output
  frame.Check();
  tracker.Check();
}

namespace {

// What a killed run leaves: WriteFileAtomic's temporaries (<output>.tmp), never complete files.
void RemoveTemporaryFiles(const std::string& output_dir) {
  std::error_code ec;
  std::vector<fs::path> temporaries;
  for (auto it = fs::recursive_directory_iterator(output_dir, ec);
       !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
    if (it->is_regular_file() && it->path().extension() == ".tmp")
      temporaries.push_back(it->path());
  }
  for (const fs::path& p : temporaries) fs::remove(p, ec);
}

}  // namespace

InferencePrecision ResolvePrecision(const std::string& name, const std::string& option,
                                    const RunOptions& options) {
  const InferencePrecision precision = ParseInferencePrecision(name, option, options.model.device);
  if (name == "auto" && options.frame.fit.model == ScaleModel::kAffine)
    return InferencePrecision::kFloat32;
  return precision;
}

RunSummary RunPipeline(const RunOptions& options, std::ostream& log) {
  options.Check();
  const Camera camera = LoadCamera(options.camera_path);
  FrameSource source({options.input, options.start, options.end, options.every, options.recursive});
  const FieldStop field_stop = CheckFirstFrame(source, options, camera);
  const std::string weights = !options.relative_depth.empty() ? std::string()
                              : options.weights.empty()       ? ShippedDepthWeights()
                                                              : options.weights;
  const nlohmann::json settings = RunSettingsJson(options, weights);
  // --resume --overwrite: redo every frame.
  const bool resume = options.resume && !options.overwrite;
  if (resume) CheckResumable(options, settings);
  PrepareOutputFolder(options.output_dir, "run",
                      {options.input, options.camera_path, options.mask, options.relative_depth},
                      options.overwrite);
  if (options.resume) RemoveTemporaryFiles(options.output_dir);
  const FrameStep step(options, camera, weights, settings.dump());
  FrameWriter frame_writer(options, camera, field_stop.inside == 0);
  ScaleTrackerOptions tracker_options = options.tracker;
  if (!source.ordered()) tracker_options.time_constant_frames = 0;  // one image: its own scale
  ScaleTracker tracker(tracker_options);

  RunSummary summary;
  std::map<std::string, double> stage_totals;
  int processed = 0;
  ProgressBar progress(log, options.verbosity == Verbosity::kNormal && isatty(STDERR_FILENO),
                       source.size_hint());

  // Frame N's outputs are encoded and written on the writer's thread while frame N + 1 is
  // computed here; the writer also keeps the summary, the log and the progress, in frame order.
  // Two frames wait at most (memory stays bounded); a failed write stops the run (InputError).
  const auto write_frame = [&](ComputedFrame& f) {
    RunFrameRow row = f.row;
    if (!f.done) {
      try {
        const FrameRecord& record = frame_writer.Write(f);
        row = RowFromRecord(record);
        for (const auto& [k, v] : record.timings_ms) stage_totals[k] += v;
        ++processed;
        if (options.verbosity == Verbosity::kVerbose) {
          log << f.stem << ": " << ToString(row.status) << ", scale " << ToString(row.scale_source)
              << ", " << std::setprecision(3) << row.total_ms << " ms\n";
        }
      } catch (const InputError& e) {
        // The output cannot be written (a full disk, a folder gone): every later frame would
        // fail the same way. OrderedWorker hands this to the next Push, which ends the run.
        throw InputError(std::string(e.what()) + "; the run stopped at frame " + f.stem +
                         ": the frames before it are complete, and --resume goes on from there");
      }
    }
    if (row.status == FrameStatus::kError) {
      log << "\n" << f.stem << ": " << row.reason << "\n";  // even with --quiet
    }
    summary.rows.push_back(row);
    progress.Tick(static_cast<int>(summary.rows.size()));
  };
  OrderedWorker writer(2);
  const auto queue = [&](std::shared_ptr<ComputedFrame> f) {
    writer.Push([f, &write_frame] { write_frame(*f); });
  };

  const auto loop_start = Clock::now();
  std::string stem, read_error, where;
  cv::Mat image;
  std::string sequence;  // a subfolder of a --recursive input: each is a sequence of its own
  while (source.Next(stem, image, read_error, where)) {
    const fs::path base = fs::path(options.output_dir) / stem;
    const std::string json_path = base.string() + ".json";
    const std::string frame_sequence = fs::path(stem).parent_path().generic_string();
    if (frame_sequence != sequence) {
      sequence = frame_sequence;
      tracker = ScaleTracker(tracker_options);  // a new scene: nothing carried over
      std::error_code ec;
      fs::create_directories(base.parent_path(), ec);
    }
    auto f = std::make_shared<ComputedFrame>();
    f->stem = stem;
    f->base = base.string();
    f->row.frame = stem;
    if (resume && fs::exists(json_path)) {
      try {
        const FrameRecord record = ReadFrameRecord(json_path);
        if (record.filter_state) tracker = ScaleTracker(tracker_options, *record.filter_state);
        f->row = RowFromRecord(record);
        f->row.resumed = true;
        f->done = true;
        queue(f);
        continue;
      } catch (const InputError&) {
        // An unreadable record: the frame is done again.
      }
    }
    const auto frame_start = Clock::now();
    try {
      if (image.empty()) throw InputError(read_error);
      step.Compute(stem, image, where, tracker, *f);
    } catch (const InputError& e) {
      f->row.status = FrameStatus::kError;
      f->row.reason = e.what();
      f->row.total_ms = MsSince(frame_start);
      f->done = true;
    }
    queue(f);
  }
  writer.Finish();
  summary.frames_wall_ms = MsSince(loop_start);
  progress.Done();
  if (source.ended_early_at() >= 0) {
    // Even with --quiet: frames the user expects are missing.
    summary.input_ended_early =
        options.input + ": the video ended after " + std::to_string(source.ended_early_at()) +
        " frames, " +
        (options.end >= 0 ? "before --end " + std::to_string(options.end)
                          : "of the " + std::to_string(source.declared_frames()) +
                                " its container declares (a truncated or damaged file?)");
    log << summary.input_ended_early << "\n";
  }

  CountFrames(summary);
  for (const auto& [k, v] : stage_totals) summary.mean_stage_ms[k] = processed ? v / processed : 0;
  summary.skipped_files = source.skipped();
  summary.field_stop = field_stop.note;
  WriteRunSummary(options, settings, field_stop, summary);
  return summary;
}

}  // namespace endoscale
