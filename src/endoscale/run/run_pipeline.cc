#include "endoscale/run/run_pipeline.h"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <optional>
#include <ostream>
#include <sstream>

#include "endoscale/core/calibration_io.h"
#include "endoscale/core/errors.h"
#include "endoscale/core/models.h"
#include "endoscale/core/ordered_worker.h"
#include "endoscale/core/progress.h"
#include "endoscale/core/statistics.h"
#include "endoscale/core/timing.h"
#include "endoscale/core/version.h"
#include "endoscale/io/files.h"
#include "endoscale/io/output_folder.h"
#include "endoscale/io/ply.h"
#include "endoscale/io/relative_map.h"
#include "endoscale/pose/pose_record.h"
#include "endoscale/run/frame_outputs.h"
#include "endoscale/run/frame_source.h"

namespace endoscale {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

std::string SizeText(int width, int height) {
  return std::to_string(width) + "x" + std::to_string(height);
}

// Why a frame of `image_size` cannot be used with `camera` (calibrated in `camera_path`), with
// the fix; empty when the sizes agree.
std::string CalibrationSizeProblem(const cv::Size& image_size, const Camera& camera,
                                   const std::string& camera_path, const std::string& where) {
  if (image_size.width == camera.width() && image_size.height == camera.height()) return {};
  return camera_path + " is calibrated for " + SizeText(camera.width(), camera.height()) +
         ", the frames are " + SizeText(image_size.width, image_size.height) + " (" + where +
         "): give a calibration for this size, or resize the frames to " +
         SizeText(camera.width(), camera.height());
}

// A per-frame file: `spec` itself when it is a file, else <spec>/<stem><suffix> for the first
// suffix that exists.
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

// The given mask of frame `stem`, checked against the frames' size.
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

// The given relative map of frame `stem`, checked against the frames' size.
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

// Before any work: the first frame against the calibration, and its mask and relative map (when
// they exist) against the frame. Throws InputError naming the file, what is wrong and the fix.
// Returns the field stop found on it (every pixel inside when the frame cannot be read).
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

// What shapes a run's results: compared on --resume, recorded in every record and in
// summary.json.
nlohmann::json RunSettingsJson(const RunOptions& o, const std::string& weights) {
  const auto digest_or_empty = [](const std::string& path) {
    return path.empty() ? std::string() : FileDigest(path);
  };
  nlohmann::json j;
  j["version"] = EndoscaleVersion();
  j["camera"] = {{"path", o.camera_path}, {"digest", FileDigest(o.camera_path)}};
  j["input"] = o.input;
  // --start / --end may change on --resume (a run goes on further); --every changes what the
  // scale filter sees.
  j["every"] = o.every;
  j["recursive"] = o.recursive;
  j["radius_mm"] = o.frame.pose.radius_mm;
  if (o.mask.empty()) {
    j["segmenter"] = {{"name", o.segmenter.name},
                      {"weights", o.segmenter.weights},
                      {"weights_digest", digest_or_empty(o.segmenter.weights)}};
  } else {
    j["mask"] = o.mask;
  }
  j["refine_edges"] = o.refine_edges_on_image;
  j["field_stop"] = o.field_stop.enabled;
  if (o.relative_depth.empty()) {
    j["depth_model"] = {{"weights", weights},
                        {"digest", FileDigest(weights)},
                        {"size", SizeText(o.depth.size.width, o.depth.size.height)},
                        {"fuse_size", SizeText(o.depth.fuse_size.width, o.depth.fuse_size.height)},
                        {"normalization", static_cast<int>(o.model.normalization)},
                        {"precision", static_cast<int>(o.model.precision)}};
  } else {
    j["relative_depth"] = {
        {"path", o.relative_depth},
        {"kind", o.relative_kind == RelativeDepthKind::kDisparity ? "disparity" : "depth"}};
  }
  j["scale"] = {{"model", std::string(ToString(o.frame.fit.model))},
                {"estimator", std::string(ToString(o.frame.fit.estimator))},
                {"time_constant_frames", o.tracker.time_constant_frames},
                {"max_log_std", o.frame.max_log_std}};
  j["max_depth_mm"] = o.max_depth_mm;
  j["ply"] = o.ply ? nlohmann::json(o.ply_stride) : nlohmann::json(false);
  return j;
}

// The first setting in which `before` and `now` differ ("scale.model: \"affine\" then,
// \"scale\" now"), or an empty string. Settings absent from `before` count as different.
std::string FirstDifference(const nlohmann::json& before, const nlohmann::json& now,
                            const std::string& prefix = "") {
  for (const auto& [key, value] : now.items()) {
    const std::string name = prefix.empty() ? key : prefix + "." + key;
    if (!before.contains(key)) return name + ": not recorded then";
    if (value.is_object() && before[key].is_object()) {
      const std::string d = FirstDifference(before[key], value, name);
      if (!d.empty()) return d;
    } else if (before[key] != value) {
      return name + ": " + before[key].dump() + " then, " + value.dump() + " now";
    }
  }
  return {};
}

// --resume: the settings of the frames already done must be these (else their results and the
// new ones would be mixed). Throws InputError naming the first difference and the fix.
void CheckResumable(const RunOptions& o, const nlohmann::json& settings) {
  if (!fs::is_directory(o.output_dir)) return;
  for (const auto& e : fs::recursive_directory_iterator(o.output_dir)) {
    const std::string name = e.path().filename().string();
    if (!EndsWith(name, ".json") || name == "summary.json") continue;
    nlohmann::json record;
    try {
      std::ifstream in(e.path());
      record = nlohmann::json::parse(in);
    } catch (const std::exception&) {
      continue;  // unreadable: that frame is done again
    }
    const std::string difference = record.contains("settings")
                                       ? FirstDifference(record["settings"], settings)
                                       : "settings: not recorded (an older version's run)";
    if (!difference.empty()) {
      throw InputError(o.output_dir,
                       "--resume: its frames were made with other settings (" + difference +
                           "): resume with the same options, or give --overwrite to redo every "
                           "frame, or a new --output");
    }
    return;  // one record tells: every record of a run has the same settings
  }
}

nlohmann::json ScaleJson(const TrackedScale& t, const FrameScale& fs) {
  nlohmann::json j;
  j["source"] = std::string(ToString(t.source));
  if (t.source != ScaleSource::kNone) {
    j["eta"] = t.fit.eta;
    j["gamma"] = t.fit.gamma;
    j["space"] = std::string(ToString(t.fit.space));
    j["model"] = std::string(ToString(t.fit.model));
    j["log_std"] = t.fit.log_std;
  }
  j["samples"] = fs.samples.size();
  j["instruments"] = fs.fit ? fs.fit->instruments : 0;
  if (fs.fit) {
    j["frame_fit"] = {{"eta", fs.fit->eta},
                      {"gamma", fs.fit->gamma},
                      {"model", std::string(ToString(fs.fit->model))},
                      {"log_std", fs.fit->log_std},
                      {"samples", fs.fit->samples},
                      {"instruments", fs.fit->instruments},
                      {"groups", fs.fit->groups},
                      {"residual", fs.fit->residual},
                      {"inliers", fs.fit->inliers},
                      {"relative_spread", fs.fit->relative_spread},
                      {"innovation_sigmas", t.innovation_sigmas}};
  }
  j["residual"] = fs.fit ? fs.fit->residual : 0.0;
  j["outlier_rejected"] = t.outlier;
  if (!fs.fit) j["reason"] = fs.failure;
  return j;
}

nlohmann::json StateJson(const ScaleTrackerState& s) {
  return {{"initialised", s.initialised},
          {"log_eta", s.log_eta},
          {"variance", s.variance},
          {"gamma", s.gamma},
          {"space", std::string(ToString(s.space))},
          {"model", std::string(ToString(s.model))},
          {"consecutive_outliers", s.consecutive_outliers},
          {"carried_frames", s.carried_frames}};
}

ScaleTrackerState StateFromJson(const nlohmann::json& j) {
  ScaleTrackerState s;
  s.initialised = j.at("initialised").get<bool>();
  s.log_eta = j.at("log_eta").get<double>();
  s.variance = j.at("variance").get<double>();
  s.gamma = j.at("gamma").get<double>();
  s.space =
      j.at("space").get<std::string>() == "depth" ? DepthSpace::kDepth : DepthSpace::kInverseDepth;
  s.model = ParseScaleModel(j.at("model").get<std::string>(), "filter_state.model");
  s.consecutive_outliers = j.at("consecutive_outliers").get<int>();
  s.carried_frames = j.at("carried_frames").get<int>();
  return s;
}

// The metric map's distribution over the pixels with a depth (> 0): what a user checks first
// (is the scene at a plausible distance, does it stay there over a static camera's frames).
nlohmann::json DepthStatsJson(const cv::Mat& depth_mm) {
  std::vector<double> known;
  known.reserve(depth_mm.total());
  for (int v = 0; v < depth_mm.rows; ++v) {
    const float* row = depth_mm.ptr<float>(v);
    for (int u = 0; u < depth_mm.cols; ++u) {
      if (row[u] > 0) known.push_back(row[u]);
    }
  }
  nlohmann::json j = {{"known_fraction", known.size() / static_cast<double>(depth_mm.total())}};
  if (known.empty()) return j;
  j["median"] = Quantile(known, 0.5);
  j["p10"] = Quantile(known, 0.1);
  j["p90"] = Quantile(known, 0.9);
  return j;
}

RunFrameRow RowFromRecord(const nlohmann::json& j) {
  RunFrameRow r;
  r.frame = j.value("frame", "");
  r.status = j.value("status", "");
  r.reason = j.value("reason", "");
  if (j.contains("scale")) {
    const auto& s = j["scale"];
    r.scale_source = s.value("source", "none");
    r.scale_model = s.value("model", "");
    r.eta = s.value("eta", 0.0);
    r.gamma = s.value("gamma", 0.0);
    r.log_std = s.value("log_std", 0.0);
    r.samples = s.value("samples", 0);
    r.scale_instruments = s.value("instruments", 0);
  }
  if (j.contains("instruments")) {
    for (const auto& i : j["instruments"]) r.instruments_ok += i.value("status", "") == "ok";
  }
  if (j.contains("depth_mm")) r.median_depth_mm = j["depth_mm"].value("median", 0.0);
  if (j.contains("timings_ms")) r.total_ms = j["timings_ms"].value("total", 0.0);
  return r;
}

// One frame as computed, for the writer: its outputs, or its final row (resumed or failed).
struct FrameToWrite {
  std::string stem;
  fs::path base;
  bool done = false;  // `row` is final, nothing to write
  RunFrameRow row;
  cv::Mat image, relative;
  FrameScale frame_scale;
  TrackedScale tracked;
  ScaleTrackerState filter_state;
  std::map<std::string, double> ms;
};

// Writes a computed frame's outputs (the metric or relative map, its PNG, the point cloud, the
// overlay, and last the JSON record that marks the frame complete) and returns its row.
RunFrameRow WriteFrameOutputs(FrameToWrite& f, const RunOptions& options, const Camera& camera,
                              const nlohmann::json& settings, const cv::Mat& outside_field_stop,
                              cv::Mat& ray_grid) {
  const auto t = Clock::now();
  const std::string& stem = f.stem;
  const std::string base = f.base.string();
  const TrackedScale& tracked = f.tracked;
  const FrameScale& frame_scale = f.frame_scale;
  std::string caption;
  nlohmann::json depth_stats;
  if (tracked.source != ScaleSource::kNone) {
    cv::Mat depth = ApplyScale(f.relative, tracked.fit, options.max_depth_mm);
    depth.setTo(0, outside_field_stop);  // nothing is seen there
    depth_stats = DepthStatsJson(depth);
    WriteImageAtomic(base + ".depth.tiff", depth);
    const std::vector<uchar> png = DepthPngWithLegend(depth);
    WriteFileAtomic(base + ".depth.png", std::string(png.begin(), png.end()));
    if (options.ply) {
      if (ray_grid.empty()) ray_grid = RayGrid(camera, options.ply_stride);
      WritePointCloudPly(base + ".ply", depth, f.image, ray_grid, options.ply_stride);
    }
    std::ostringstream c;
    c << stem << "  scale " << ToString(tracked.source) << "  eta " << std::setprecision(4)
      << tracked.fit.eta << " +-" << std::setprecision(2) << 100 * tracked.fit.log_std << "%";
    if (tracked.fit.model == ScaleModel::kAffine) {
      c << "  gamma " << std::setprecision(4) << tracked.fit.gamma;
    }
    caption = c.str();
  } else {
    // No scale at all: the map is written as what it is, relative.
    cv::Mat seen = f.relative.clone();
    seen.setTo(0, outside_field_stop);
    WriteImageAtomic(base + ".relative.tiff", seen);
    caption = stem + "  no scale: depth is relative only";
  }
  WriteImageAtomic(base + ".overlay.png", DrawOverlay(f.image, frame_scale.poses, camera, caption));
  f.ms["write"] = MsSince(t);
  f.ms["total"] += f.ms["write"];  // the frame's own work, not its wait in the queue

  nlohmann::json record = PoseRecordJson(stem, frame_scale.poses, f.ms);
  if (tracked.source == ScaleSource::kNone) {
    record["status"] =
        frame_scale.poses.status == Status::kOk ? "no_scale" : record["status"].get<std::string>();
    record["reason"] = frame_scale.failure;
  } else if (!frame_scale.fit) {
    record["reason"] = frame_scale.failure + " (scale carried from an earlier frame)";
  }
  record["scale"] = ScaleJson(tracked, frame_scale);
  record["depth_unit"] = tracked.source == ScaleSource::kNone ? "relative" : "mm";
  if (!depth_stats.is_null()) record["depth_mm"] = depth_stats;
  record["filter_state"] = StateJson(f.filter_state);
  record["settings"] = settings;
  WriteFileAtomic(base + ".json", record.dump(2) + "\n");  // last: marks the frame complete
  return RowFromRecord(record);
}

}  // namespace

void RunOptions::Check() const {
  if (input.empty()) throw InputError("--input", "is required");
  if (camera_path.empty()) throw InputError("--camera", "is required (the calibration file)");
  if (output_dir.empty()) throw InputError("--output", "is required");
  if (mask.empty()) segmenter.Check();
  field_stop.Check();
  if (relative_depth.empty() && weights.empty() && ShippedDepthWeights().empty()) {
    throw InputError("--relative-depth",
                     "or --weights is required: the shipped depth model (models/monodepth2_synth) "
                     "was not found; set ENDOSCALE_MODELS_DIR");
  }
  if (start < 0) throw InputError("--start", "must be >= 0");
  if (end >= 0 && end <= start) throw InputError("--end", "must be greater than --start");
  if (every < 1) throw InputError("--every", "must be >= 1");
  if (ply_stride < 1) throw InputError("--ply-stride", "must be >= 1");
  if (!(max_depth_mm > 0)) throw InputError("--max-depth-mm", "must be > 0");
  if (relative_depth.empty()) depth.Check();  // the network's sizes, before any output
  frame.Check();
  tracker.Check();
}

RunSummary RunPipeline(const RunOptions& options, std::ostream& log) {
  options.Check();
  const Camera camera = LoadCamera(options.camera_path);
  FrameSource source({options.input, options.start, options.end, options.every, options.recursive});
  const FieldStop field_stop = CheckFirstFrame(source, options, camera);
  const cv::Mat outside_field_stop = field_stop.inside == 0;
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
  std::unique_ptr<Segmenter> segmenter;
  if (options.mask.empty()) segmenter = MakeSegmenter(options.segmenter);
  // A predicted mask's boundary is biased where the tool's shading meets the tissue (a pixel or
  // so on the darker side): its edges are then refined on the image.
  const bool refine_edges = options.refine_edges_on_image || segmenter != nullptr;
  std::unique_ptr<RelativeDepthModel> model;
  if (options.relative_depth.empty()) model = LoadRelativeDepthModel(weights, options.model);
  ScaleTrackerOptions tracker_options = options.tracker;
  if (!source.ordered()) tracker_options.time_constant_frames = 0;  // one image: its own scale
  ScaleTracker tracker(tracker_options);

  RunSummary summary;
  std::map<std::string, double> stage_totals;
  int processed = 0;
  ProgressBar progress(log, options.verbosity == Verbosity::kNormal && isatty(STDERR_FILENO),
                       source.size_hint());
  cv::Mat ray_grid;  // the writer's

  // Frame N's outputs are encoded and written on the writer's thread while frame N + 1 is
  // computed here; the writer also keeps the summary, the log and the progress, in frame order.
  // Two frames wait at most (memory stays bounded); a failed write stops the run.
  const auto write_frame = [&](FrameToWrite& f) {
    RunFrameRow row = f.row;
    if (!f.done) {
      try {
        row = WriteFrameOutputs(f, options, camera, settings, outside_field_stop, ray_grid);
        for (const auto& [k, v] : f.ms) stage_totals[k] += v;
        ++processed;
        if (options.verbosity == Verbosity::kVerbose) {
          log << f.stem << ": " << row.status << ", scale " << row.scale_source << ", "
              << std::setprecision(3) << f.ms["total"] << " ms\n";
        }
      } catch (const InputError& e) {
        row.status = "error";
        row.reason = e.what();
      }
    }
    if (row.status == "error") {
      log << "\n" << f.stem << ": " << row.reason << "\n";  // even with --quiet
    }
    summary.rows.push_back(row);
    progress.Tick(static_cast<int>(summary.rows.size()));
  };
  OrderedWorker writer(2);
  const auto queue = [&](std::shared_ptr<FrameToWrite> f) {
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
    auto f = std::make_shared<FrameToWrite>();
    f->stem = stem;
    f->base = base;
    f->row.frame = stem;
    if (resume && fs::exists(json_path)) {
      try {
        std::ifstream in(json_path);
        const nlohmann::json record = nlohmann::json::parse(in);
        if (record.contains("filter_state")) {
          tracker = ScaleTracker(tracker_options, StateFromJson(record["filter_state"]));
        }
        f->row = RowFromRecord(record);
        f->row.resumed = true;
        f->done = true;
        queue(f);
        continue;
      } catch (const std::exception&) {
        // An unreadable record: the frame is done again.
      }
    }
    const auto frame_start = Clock::now();
    std::map<std::string, double>& ms = f->ms;
    try {
      if (image.empty()) throw InputError(read_error);
      const std::string size_problem =
          CalibrationSizeProblem(image.size(), camera, options.camera_path, where);
      if (!size_problem.empty()) throw InputError(size_problem);
      auto t = Clock::now();
      cv::Mat mask;
      if (segmenter) {
        ms["read"] = MsSince(t);
        t = Clock::now();
        mask = PoseMask(segmenter->Segment(image));
        ms["segmentation"] = MsSince(t);
      } else {
        mask = ReadFrameMask(options, stem, image.size());
        ms["read"] = MsSince(t);
      }

      t = Clock::now();
      bool is_disparity = true;
      if (model) {
        DepthEstimatorOptions depth = options.depth;
        depth.output_kind = RelativeDepthKind::kDisparity;
        const DepthEstimate e = EstimateRelativeDepth(*model, image, depth);
        f->relative = e.values;
        ms["fusion"] = e.fusion_ms;
      } else {
        f->relative = ReadFrameRelative(options, stem, image.size());
        is_disparity = options.relative_kind == RelativeDepthKind::kDisparity;
      }
      ms["relative_depth"] = MsSince(t);

      t = Clock::now();
      f->frame_scale = SolveFrameScale(
          mask, refine_edges ? image : cv::Mat(), f->relative,
          is_disparity ? DepthSpace::kInverseDepth : DepthSpace::kDepth, camera, options.frame);
      ms["pose_and_scale"] = MsSince(t);
      f->tracked = tracker.Update(f->frame_scale.fit);
      f->filter_state = tracker.state();
      f->image = image.clone();            // the source reuses its buffer for the next frame
      ms["total"] = MsSince(frame_start);  // the writer adds its own time
    } catch (const InputError& e) {
      f->row.status = "error";
      f->row.reason = e.what();
      f->row.total_ms = MsSince(frame_start);
      f->done = true;
    }
    queue(f);
  }
  writer.Finish();
  summary.frames_wall_ms = MsSince(loop_start);
  progress.Done();
  if (source.ended_early_at() >= 0 && options.verbosity != Verbosity::kQuiet) {
    log << options.input << ": the video ended after " << source.ended_early_at()
        << " frames, before --end " << options.end << "\n";
  }

  for (const auto& r : summary.rows) {
    if (r.status == "error") {
      ++summary.frames_failed;
    } else if (r.scale_source == "this_frame") {
      ++summary.frames_with_scale;
    } else if (r.scale_source == "carried") {
      ++summary.frames_carried;
    } else {
      ++summary.frames_without_scale;
    }
  }
  for (const auto& [k, v] : stage_totals) summary.mean_stage_ms[k] = processed ? v / processed : 0;
  summary.skipped_files = source.skipped();
  summary.field_stop = field_stop.note;

  nlohmann::json frames = nlohmann::json::array();
  std::ostringstream csv;
  csv << "frame,status,scale_source,scale_model,eta,gamma,scale_log_std,samples,scale_instruments,"
         "instruments_ok,median_depth_mm,total_ms,reason\n";
  for (const auto& r : summary.rows) {
    frames.push_back({{"frame", r.frame},
                      {"status", r.status},
                      {"reason", r.reason},
                      {"scale_source", r.scale_source},
                      {"scale_model", r.scale_model},
                      {"eta", r.eta},
                      {"gamma", r.gamma},
                      {"scale_log_std", r.log_std},
                      {"samples", r.samples},
                      {"scale_instruments", r.scale_instruments},
                      {"instruments_ok", r.instruments_ok},
                      {"median_depth_mm", r.median_depth_mm},
                      {"total_ms", r.total_ms}});
    std::string reason = r.reason;
    for (char& c : reason) {
      if (c == '"') c = '\'';
    }
    csv << r.frame << "," << r.status << "," << r.scale_source << "," << r.scale_model << ","
        << std::setprecision(10) << r.eta << "," << r.gamma << "," << std::setprecision(4)
        << r.log_std << "," << r.samples << "," << r.scale_instruments << "," << r.instruments_ok
        << "," << std::setprecision(4) << r.median_depth_mm << "," << r.total_ms << ",\"" << reason
        << "\"\n";
  }
  const nlohmann::json summary_json = {{"input", options.input},
                                       {"camera", options.camera_path},
                                       {"settings", settings},
                                       {"frames", frames},
                                       {"frames_with_scale", summary.frames_with_scale},
                                       {"frames_carried", summary.frames_carried},
                                       {"frames_without_scale", summary.frames_without_scale},
                                       {"frames_failed", summary.frames_failed},
                                       {"skipped_files", summary.skipped_files},
                                       {"field_stop",
                                        {{"found", field_stop.found},
                                         {"outside_fraction", field_stop.outside_fraction},
                                         {"note", field_stop.note}}},
                                       {"mean_stage_ms", summary.mean_stage_ms},
                                       {"frames_wall_ms", summary.frames_wall_ms}};
  WriteFileAtomic((fs::path(options.output_dir) / "summary.json").string(),
                  summary_json.dump(2) + "\n");
  WriteFileAtomic((fs::path(options.output_dir) / "summary.csv").string(), csv.str());
  return summary;
}

}  // namespace endoscale
