#include "endoscale/eval/dataset_benchmark.h"

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "endoscale/core/errors.h"
#include "endoscale/core/machine.h"
#include "endoscale/core/models.h"
#include "endoscale/core/threads.h"
#include "endoscale/core/timing.h"
#include "endoscale/datasets/synth_layout.h"
#include "endoscale/depth/depth_estimator.h"
#include "endoscale/io/files.h"
#include "endoscale/io/output_folder.h"
#include "endoscale/segmentation/segmenter.h"

namespace endoscale {
namespace {

namespace fs = std::filesystem;

// A table held as text cells, written as Markdown or CSV.
struct TextTable {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;

  std::string Markdown() const {
    std::ostringstream out;
    auto line = [&](const std::vector<std::string>& cells) {
      out << "|";
      for (const auto& c : cells) out << " " << c << " |";
      out << "\n";
    };
    line(header);
    out << "|";
    for (size_t i = 0; i < header.size(); ++i) out << (i == 0 ? "---|" : "---:|");
    out << "\n";
    for (const auto& r : rows) line(r);
    return out.str();
  }

  std::string Csv() const {
    std::ostringstream out;
    auto line = [&](const std::vector<std::string>& cells) {
      for (size_t i = 0; i < cells.size(); ++i) {
        const bool quote = cells[i].find_first_of(",\"") != std::string::npos;
        std::string c = cells[i];
        if (quote) {
          std::string escaped;
          for (char ch : c) escaped += ch == '"' ? std::string("\"\"") : std::string(1, ch);
          c = "\"" + escaped + "\"";
        }
        out << (i ? "," : "") << c;
      }
      out << "\n";
    };
    line(header);
    for (const auto& r : rows) line(r);
    return out.str();
  }
};

std::string Fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  return buf;
}

TextTable DepthTable(const DatasetBenchmark& b, const std::vector<std::string>& names,
                     bool with_time) {
  TextTable t;
  t.header = {"variant",    "Abs Rel",   "Sq Rel",         "RMSE (mm)",
              "RMSE log",   "d<1.25",    "d<1.25^2",       "d<1.25^3",
              "scale mean", "scale std", "metric Abs Rel", "frames with depth"};
  if (with_time) t.header.push_back("ms/frame");
  for (const VariantResult& v : b.variants) {
    if (!names.empty() && std::find(names.begin(), names.end(), v.variant.name) == names.end())
      continue;
    const DepthMetrics& m = v.overall.median_scaled.mean;
    const bool relative = v.variant.network_only;  // no metric scale: those columns mean nothing
    std::vector<std::string> row = {
        v.variant.description,
        Fixed(m.abs_rel, 3),
        Fixed(m.sq_rel, 3),
        Fixed(m.rmse, 3),
        Fixed(m.rmse_log, 3),
        Fixed(m.a1, 3),
        Fixed(m.a2, 3),
        Fixed(m.a3, 3),
        relative ? "-" : Fixed(v.overall.ratio_mean, 3),
        relative ? "-" : Fixed(v.overall.ratio_std, 3),
        relative ? "-" : Fixed(v.overall.metric.mean.abs_rel, 3),
        std::to_string(v.overall.median_scaled.frames) + "/" + std::to_string(v.frames)};
    if (with_time) row.push_back(Fixed(v.ms_per_frame, 1));
    t.rows.push_back(row);
  }
  return t;
}

const VariantResult* PoseVariant(const DatasetBenchmark& b) {
  for (const VariantResult& v : b.variants) {
    if (v.variant.name == "pipeline") return &v;
  }
  return b.variants.empty() ? nullptr : &b.variants.front();
}

TextTable PoseTable(const DatasetBenchmark& b) {
  TextTable t;
  t.header = {"sequence",   "Ori X (deg)", "Ori Y (deg)", "angle (deg)", "tip x (mm)",
              "tip y (mm)", "tip z (mm)",  "matched",     "missed"};
  const VariantResult* v = PoseVariant(b);
  if (!v) return t;
  auto row = [&](const std::string& name, const PoseSummary& p) {
    t.rows.push_back({name, Fixed(p.ori_x, 2), Fixed(p.ori_y, 2), Fixed(p.angle, 2),
                      Fixed(p.tip_x, 2), Fixed(p.tip_y, 2), Fixed(p.tip_z, 2),
                      std::to_string(p.instruments), std::to_string(p.missed)});
  };
  for (const SequenceEvaluation& s : v->sequences) row(s.sequence, s.evaluation.pose);
  row("all", v->overall.pose);
  return t;
}

// How Table 3's times were measured: "ms/frame is the frame loop's wall clock on CPU, N threads,
// the depth network in P" (the pipeline variant's threads and precision).
std::string TimedWith(const DatasetBenchmark& b) {
  const VariantResult* v = PoseVariant(b);
  if (!v) return "no variant timed";
  return "ms/frame is the frame loop's wall clock on " + b.cpu + ", " + std::to_string(v->threads) +
         (v->threads == 1 ? " thread" : " threads") + ", the depth network in " + v->precision;
}

// The evaluation of what run wrote under pred_dir; empty (no frame) when it wrote no metric
// depth at all (no frame got a scale), which MatchDepthFiles would refuse.
DepthEvaluation EvaluateRun(const std::string& pred_dir, const std::string& gt_dir,
                            double max_depth_mm) {
  if (!HasDepthFiles(pred_dir)) {
    DepthEvaluation none;
    none.skipped.push_back(pred_dir + ": no frame got a metric scale");
    return none;
  }
  return EvaluateDepth(MatchDepthFiles(pred_dir, gt_dir), max_depth_mm);
}

// The depth network alone on a sequence folder's frames: <stem>.depth.tiff in the network's
// depth units. Returns (frames, total ms).
std::pair<int, double> RunNetworkOnly(const RunOptions& run, const fs::path& sequence_dir,
                                      const ConvertOptions& selection, bool select) {
  const std::string weights = run.weights.empty() ? ShippedDepthWeights() : run.weights;
  if (weights.empty())
    throw OptionError("RunOptions.weights", "no depth model (none given, none shipped)");
  const std::unique_ptr<RelativeDepthModel> model = LoadRelativeDepthModel(weights, run.model);
  DepthEstimatorOptions options = run.depth;
  options.output_kind = RelativeDepthKind::kDepth;
  PrepareOutputFolder(run.output_dir, "run", {run.input}, run.overwrite);
  int frames = 0;
  double ms = 0;
  const std::vector<std::string> stems = SequenceFrameStems(sequence_dir.string());
  for (size_t i = 0; i < stems.size(); ++i) {
    if (select && (i % selection.every != 0 || (selection.max_frames_per_sequence > 0 &&
                                                frames >= selection.max_frames_per_sequence)))
      continue;
    const cv::Mat image =
        ReadImageFile((sequence_dir / (stems[i] + ".png")).string(), cv::IMREAD_COLOR);
    const auto start = std::chrono::steady_clock::now();
    const DepthEstimate depth = EstimateRelativeDepth(*model, image, options);
    ms += MsSince(start);
    WriteImageAtomic((fs::path(run.output_dir) / (stems[i] + ".depth.tiff")).string(),
                     depth.values);
    ++frames;
  }
  return {frames, ms};
}

bool HasMasks(const fs::path& sequence_dir) {
  for (const auto& entry : fs::directory_iterator(sequence_dir)) {
    const std::string name = entry.path().filename().string();
    if (EndsWith(name, ".mask.png")) return true;
  }
  return false;
}

}  // namespace

std::vector<PipelineVariant> PaperVariants(const RunOptions& base, bool dataset_has_masks) {
  std::vector<PipelineVariant> v;
  auto add = [&](const std::string& name, const std::string& description) -> RunOptions& {
    PipelineVariant p;
    p.name = name;
    p.description = description;
    p.run = base;
    p.run.depth.size = cv::Size(320, 256);
    p.run.depth.fuse_size = cv::Size(480, 384);
    v.push_back(p);
    return v.back().run;
  };
  add("pipeline", "pipeline (320x256 + 480x384 fused; --preset paper)");
  add("network_only", "depth network alone, 320x256 (no scale recovery)").depth.fuse_size =
      cv::Size();
  v.back().network_only = true;
  add("low_only", "320x256 only (no fusion; --preset fast)").depth.fuse_size = cv::Size();
  add("fuse_640", "320x256 + 640x512 fused").depth.fuse_size = cv::Size(640, 512);
  add("least_squares", "least-squares scale fit (the paper's)").frame.fit.estimator =
      ScaleEstimator::kLeastSquares;
  add("per_frame_scale", "per-frame scale (no temporal filter)").tracker.time_constant_frames = 0;
  // The same frames under the other scale model, so that the table shows what it changes.
  const bool base_affine = base.frame.fit.model == ScaleModel::kAffine;
  add(base_affine ? "scale_model" : "affine_model",
      base_affine ? "scale model D = eta f(z)" : "affine model D = eta f(z) + gamma")
      .frame.fit.model = base_affine ? ScaleModel::kScale : ScaleModel::kAffine;
  if (!base.relative_depth.empty()) {  // maps from elsewhere: no network to run alone
    v.erase(
        std::remove_if(v.begin(), v.end(), [](const PipelineVariant& p) { return p.network_only; }),
        v.end());
  }
  if (base.segmenter.name != "lite" && !ShippedSegmenterWeights().empty()) {
    RunOptions& lite = add("lite_segmenter", "lite U-Net segmenter (synthetic-trained)");
    lite.segmenter.name = "lite";
    lite.segmenter.weights.clear();
  }
  if (dataset_has_masks) {
    add("true_masks", "true part labels instead of the segmenter");
    v.back().true_masks = true;
    // The same at the network's one input size: fusion with a pass at a size the model was not
    // trained at biases its tool pixels (bench/scale_sample_bias, docs/results.md).
    add("true_masks_low", "true part labels, 320x256 only (no fusion)").depth.fuse_size =
        cv::Size();
    v.back().true_masks = true;
  }
  return v;
}

void DatasetBenchmarkOptions::Check() const {
  if (dataset_dir.empty()) throw OptionError("DatasetBenchmarkOptions.dataset_dir", "is required");
  if (out_dir.empty()) throw OptionError("DatasetBenchmarkOptions.out_dir", "is required");
  if (layout != "auto") ParseDatasetLayout(layout, "DatasetBenchmarkOptions.layout");
  if (split.empty()) throw OptionError("DatasetBenchmarkOptions.split", "must not be empty");
  convert.Check();
  if (!(max_depth_mm > 0))
    throw OptionError("DatasetBenchmarkOptions.max_depth_mm", "must be positive");
}

DatasetBenchmark RunDatasetBenchmark(const DatasetBenchmarkOptions& o,
                                     const std::vector<PipelineVariant>& variants,
                                     std::ostream& log) {
  o.Check();
  if (variants.empty()) throw InputError("variants", "none given");
  PrepareOutputFolder(o.out_dir, "eval", {o.dataset_dir}, o.overwrite);
  DatasetBenchmark b;
  b.cpu = CpuModelName();
  b.layout = o.layout == "auto" ? DetectDatasetLayout(o.dataset_dir)
                                : ParseDatasetLayout(o.layout, "DatasetBenchmarkOptions.layout");
  if (b.layout == DatasetLayout::kSynth) {
    b.gt_root = o.dataset_dir;
    if (o.split == "all") {
      for (const char* s : {"train", "val", "test"}) {
        for (const std::string& q : ReadSplit(o.dataset_dir, s)) b.sequences.push_back(q);
      }
    } else {
      b.sequences = ReadSplit(o.dataset_dir, o.split);
    }
    if (b.sequences.empty())
      throw InputError(o.dataset_dir, "splits.json has no sequence in split '" + o.split + "'");
  } else {
    const std::string converted = (fs::path(o.out_dir) / "data").string();
    log << "eval: converting the " << ToString(b.layout) << " dataset to " << converted << "\n";
    const ConvertedDataset c = b.layout == DatasetLayout::kScared
                                   ? ConvertScared(o.dataset_dir, converted, o.convert)
                                   : ConvertHamlyn(o.dataset_dir, converted, o.convert);
    b.gt_root = c.root;
    b.sequences = c.sequences;
  }
  for (const PipelineVariant& variant : variants) {
    VariantResult result;
    result.variant = variant;
    result.precision = ToString(variant.run.model.precision);
    result.threads = ResolveThreadCount(variant.run.model.threads);
    const fs::path variant_dir = fs::path(o.out_dir) / variant.name;
    double total_ms = 0;
    for (const std::string& sequence : b.sequences) {
      const fs::path gt_dir = fs::path(b.gt_root) / sequence;
      RunOptions run = variant.run;
      run.input = gt_dir.string();
      run.camera_path = (gt_dir / "camera.yaml").string();
      run.output_dir = (variant_dir / sequence).string();
      run.verbosity = Verbosity::kQuiet;
      if (b.layout == DatasetLayout::kSynth) {
        run.start = 0;
        run.every = o.convert.every;
        run.end = o.convert.max_frames_per_sequence > 0
                      ? o.convert.max_frames_per_sequence * o.convert.every
                      : -1;
      }
      if (variant.true_masks) {
        if (!HasMasks(gt_dir)) throw InputError(gt_dir.string(), "no <stem>.mask.png to use");
        run.mask = gt_dir.string();
      }
      log << "eval: " << variant.name << " on " << sequence << "\n";
      if (variant.network_only) {
        const auto [frames, ms] =
            RunNetworkOnly(run, gt_dir, o.convert, b.layout == DatasetLayout::kSynth);
        result.frames += frames;
        total_ms += ms;
      } else {
        const RunSummary summary = RunPipeline(run, log);
        total_ms += summary.frames_wall_ms;  // the stages overlap: their sum overstates it
        result.frames += static_cast<int>(summary.rows.size());
      }
      SequenceEvaluation s;
      s.sequence = sequence;
      s.evaluation = EvaluateRun(run.output_dir, gt_dir.string(), o.max_depth_mm);
      result.sequences.push_back(s);
    }
    result.overall = EvaluateRun(variant_dir.string(), b.gt_root, o.max_depth_mm);
    result.ms_per_frame = result.frames > 0 ? total_ms / result.frames : 0;
    b.variants.push_back(result);
  }
  return b;
}

std::string Table1Markdown(const DatasetBenchmark& b) {
  return DepthTable(b, {}, false).Markdown();
}

std::string Table2Markdown(const DatasetBenchmark& b) { return PoseTable(b).Markdown(); }

std::string Table3Markdown(const DatasetBenchmark& b) {
  return DepthTable(b, {"low_only", "fuse_640", "pipeline"}, true).Markdown();
}

std::string TablesJson(const DatasetBenchmark& b) {
  nlohmann::json j;
  j["layout"] = ToString(b.layout);
  j["sequences"] = b.sequences;
  j["cpu"] = b.cpu;
  j["variants"] = nlohmann::json::array();
  for (const VariantResult& v : b.variants) {
    nlohmann::json entry = {{"name", v.variant.name},
                            {"description", v.variant.description},
                            {"frames", v.frames},
                            {"ms_per_frame", v.ms_per_frame},
                            {"precision", v.precision},
                            {"threads", v.threads},
                            {"evaluation", nlohmann::json::parse(v.overall.ToJson())}};
    nlohmann::json per_sequence = nlohmann::json::array();
    for (const SequenceEvaluation& s : v.sequences) {
      per_sequence.push_back(
          {{"sequence", s.sequence}, {"evaluation", nlohmann::json::parse(s.evaluation.ToJson())}});
    }
    entry["sequences"] = per_sequence;
    j["variants"].push_back(entry);
  }
  return j.dump(2) + "\n";
}

void WriteTables(const DatasetBenchmark& b, const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  const TextTable t1 = DepthTable(b, {}, false), t2 = PoseTable(b),
                  t3 = DepthTable(b, {"low_only", "fuse_640", "pipeline"}, true);
  const fs::path d(dir);
  WriteFileAtomic((d / "table1.md").string(), t1.Markdown());
  WriteFileAtomic((d / "table1.csv").string(), t1.Csv());
  WriteFileAtomic((d / "table2.md").string(), t2.Markdown());
  WriteFileAtomic((d / "table2.csv").string(), t2.Csv());
  WriteFileAtomic((d / "table3.md").string(), t3.Markdown());
  WriteFileAtomic((d / "table3.csv").string(), t3.Csv());
  std::ostringstream all;
  all << "Table 1: depth metrics, median-scaled per frame; scale = median(gt) / median(pred) "
         "over frames; metric Abs Rel with the recovered scale\n\n"
      << t1.Markdown() << "\nTable 2: instrument pose errors per sequence ("
      << (PoseVariant(b) ? PoseVariant(b)->variant.description : std::string("none")) << ")\n\n"
      << t2.Markdown() << "\nTable 3: fusion resolutions and the presets; " << TimedWith(b)
      << "\n\n"
      << t3.Markdown();
  WriteFileAtomic((d / "tables.md").string(), all.str());
  WriteFileAtomic((d / "tables.json").string(), TablesJson(b));
}

}  // namespace endoscale
