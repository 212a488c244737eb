#include "endoscale/eval/depth_evaluation.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "endoscale/core/errors.h"
#include "endoscale/io/files.h"
#include "endoscale/metrics/pose_errors.h"
#include "endoscale/record/frame_record.h"

namespace endoscale {
namespace {

namespace fs = std::filesystem;
constexpr const char* kDepthSuffix = ".depth.tiff";

// key -> path of every <key>.depth.tiff under root.
std::map<std::string, std::string> DepthFiles(const std::string& root) {
  std::map<std::string, std::string> files;
  const std::string suffix = kDepthSuffix;
  for (const std::string& path : FilesBelow(root)) {  // through links: merged datasets
    const std::string name = fs::path(path).filename().string();
    std::error_code error;
    if (name.size() <= suffix.size() || !EndsWith(name, suffix) ||
        !fs::is_regular_file(path, error)) {
      continue;
    }
    // lexically: a key names the file where it is seen, not where a link leads
    std::string key = fs::path(path).lexically_relative(root).generic_string();
    key.resize(key.size() - suffix.size());
    files[key] = path;
  }
  return files;
}

std::string Stem(const std::string& key) { return fs::path(key).filename().string(); }

std::string RecordBeside(const std::string& depth_path) {
  std::string record =
      depth_path.substr(0, depth_path.size() - std::string(kDepthSuffix).size()) + ".json";
  return fs::exists(record) ? record : std::string();
}

cv::Mat ReadDepth(const std::string& path) {
  const cv::Mat depth = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (depth.empty()) throw InputError(path, "cannot read the depth map");
  if (depth.type() != CV_32F) throw InputError(path, "depth must be single-channel float32 (mm)");
  return depth;
}

// Accumulates per-frame metrics into means and stds.
class MetricsAccumulator {
 public:
  void Add(const DepthMetrics& m) { frames_.push_back(m); }
  MetricsSummary Summary() const {
    MetricsSummary s;
    s.frames = static_cast<int>(frames_.size());
    if (frames_.empty()) return s;
    const auto fields = {&DepthMetrics::abs_rel,  &DepthMetrics::sq_rel, &DepthMetrics::rmse,
                         &DepthMetrics::rmse_log, &DepthMetrics::mae,    &DepthMetrics::a1,
                         &DepthMetrics::a2,       &DepthMetrics::a3,     &DepthMetrics::ratio};
    for (auto field : fields) {
      double sum = 0, sum2 = 0;
      for (const DepthMetrics& m : frames_) sum += m.*field;
      const double mean = sum / frames_.size();
      for (const DepthMetrics& m : frames_) sum2 += (m.*field - mean) * (m.*field - mean);
      s.mean.*field = mean;
      s.std.*field = std::sqrt(sum2 / frames_.size());
    }
    for (const DepthMetrics& m : frames_) {
      s.mean.counted += m.counted;
      s.mean.unknown += m.unknown;
    }
    return s;
  }

 private:
  std::vector<DepthMetrics> frames_;
};

// Sums (AddPoseErrors) to means over the matched instruments.
void MeanPoseErrors(PoseSummary& pose) {
  if (pose.instruments == 0) return;
  const double n = pose.instruments;
  for (double* v : {&pose.ori_x, &pose.ori_y, &pose.angle, &pose.tip_x, &pose.tip_y, &pose.tip_z}) {
    *v /= n;
  }
}

// Matches each predicted instrument with a tip to the unused true one nearest in direction, and
// adds their errors; true instruments left unmatched count as missed.
void AddPoseErrors(const FrameRecord& pred, const FrameTruthRecord& gt, PoseSummary& sum) {
  std::vector<bool> used(gt.instruments.size(), false);
  for (const InstrumentRecord& p : pred.instruments) {
    if (!p.solved || !p.solved->tip_mm) continue;
    const Eigen::Vector3d& a = p.solved->axis_direction;
    int best = -1;
    double best_angle = 1e9;
    for (size_t g = 0; g < gt.instruments.size(); ++g) {
      if (used[g]) continue;
      const double angle = AngleBetweenDeg(a, gt.instruments[g].axis_direction);
      if (angle < best_angle) {
        best_angle = angle;
        best = static_cast<int>(g);
      }
    }
    if (best < 0) continue;
    used[best] = true;
    const TrueInstrumentRecord& g = gt.instruments[best];
    const PoseErrors e = ComputePoseErrors(a, *p.solved->tip_mm, g.axis_direction, g.tip_mm);
    sum.ori_x += e.ori_x_deg;
    sum.ori_y += e.ori_y_deg;
    sum.angle += e.angle_deg;
    sum.tip_x += e.tip_abs_mm.x();
    sum.tip_y += e.tip_abs_mm.y();
    sum.tip_z += e.tip_abs_mm.z();
    ++sum.instruments;
  }
  sum.missed += static_cast<int>(std::count(used.begin(), used.end(), false));
}

void AddPoseErrors(const DepthPair& pair, PoseSummary& sum) {
  AddPoseErrors(ReadFrameRecord(pair.pred_record), ReadFrameTruthRecord(pair.gt_record), sum);
}

nlohmann::json MetricsJson(const MetricsSummary& s) {
  auto fields = [](const DepthMetrics& m) {
    return nlohmann::json{
        {"abs_rel", m.abs_rel}, {"sq_rel", m.sq_rel}, {"rmse", m.rmse}, {"rmse_log", m.rmse_log},
        {"mae", m.mae},         {"a1", m.a1},         {"a2", m.a2},     {"a3", m.a3}};
  };
  nlohmann::json j = fields(s.mean);
  j["std"] = fields(s.std);
  j["frames"] = s.frames;
  return j;
}

}  // namespace

bool HasDepthFiles(const std::string& root) {
  std::error_code error;
  return fs::is_directory(root, error) && !DepthFiles(root).empty();
}

std::vector<DepthPair> MatchDepthFiles(const std::string& pred_root, const std::string& gt_root) {
  const auto pred = DepthFiles(pred_root), gt = DepthFiles(gt_root);
  std::vector<DepthPair> pairs;
  for (const auto& [key, path] : pred) {
    const auto it = gt.find(key);
    if (it != gt.end())
      pairs.push_back({key, path, it->second, RecordBeside(path), RecordBeside(it->second)});
  }
  if (pairs.empty()) {
    // A flat prediction folder against a nested ground truth, or the reverse: by stem, when
    // stems are unique on both sides.
    std::map<std::string, std::string> pred_by_stem, gt_by_stem;
    bool unique = true;
    for (const auto& [key, path] : pred) unique &= pred_by_stem.emplace(Stem(key), path).second;
    for (const auto& [key, path] : gt) unique &= gt_by_stem.emplace(Stem(key), path).second;
    if (unique) {
      for (const auto& [stem, path] : pred_by_stem) {
        const auto it = gt_by_stem.find(stem);
        if (it != gt_by_stem.end())
          pairs.push_back({stem, path, it->second, RecordBeside(path), RecordBeside(it->second)});
      }
    }
  }
  if (pairs.empty()) {
    throw InputError(pred_root, "no <name>.depth.tiff here matches one under " + gt_root + " (" +
                                    std::to_string(pred.size()) + " predicted, " +
                                    std::to_string(gt.size()) + " ground-truth maps)");
  }
  return pairs;
}

DepthEvaluation EvaluateDepth(const std::vector<DepthPair>& pairs, double max_depth_mm) {
  DepthMetricsOptions scaled, metric;
  scaled.max_depth_mm = metric.max_depth_mm = max_depth_mm;
  scaled.median_scaling = true;
  metric.Check();
  MetricsAccumulator scaled_frames, metric_frames;
  DepthEvaluation out;
  long long counted = 0, unknown = 0;
  for (const DepthPair& pair : pairs) {
    const cv::Mat pred = ReadDepth(pair.pred_depth), gt = ReadDepth(pair.gt_depth);
    if (pred.size() != gt.size()) {
      throw InputError(pair.pred_depth,
                       "size " + std::to_string(pred.cols) + "x" + std::to_string(pred.rows) +
                           " differs from the ground truth's " + std::to_string(gt.cols) + "x" +
                           std::to_string(gt.rows));
    }
    const auto m = ComputeDepthMetrics(pred, gt, metric);
    const auto s = ComputeDepthMetrics(pred, gt, scaled);
    if (!m || !s) {
      out.skipped.push_back(pair.key + ": " + (m ? s.error().reason : m.error().reason));
      continue;
    }
    metric_frames.Add(*m);
    scaled_frames.Add(*s);
    counted += m->counted;
    unknown += m->unknown;
    if (!pair.pred_record.empty() && !pair.gt_record.empty()) {
      AddPoseErrors(pair, out.pose);
    }
  }
  out.metric = metric_frames.Summary();
  out.median_scaled = scaled_frames.Summary();
  out.ratio_mean = out.median_scaled.mean.ratio;
  out.ratio_std = out.median_scaled.std.ratio;
  out.unknown_fraction =
      counted + unknown > 0 ? static_cast<double>(unknown) / (counted + unknown) : 0;
  MeanPoseErrors(out.pose);
  return out;
}

PoseSummary FramePoseErrors(const DepthPair& pair) {
  PoseSummary pose;
  AddPoseErrors(pair, pose);
  MeanPoseErrors(pose);
  return pose;
}

std::string DepthEvaluation::ToJson() const {
  nlohmann::json j;
  j["median_scaled"] = MetricsJson(median_scaled);
  j["metric"] = MetricsJson(metric);
  j["median_scaling_ratio"] = {{"mean", ratio_mean}, {"std", ratio_std}};
  j["unknown_fraction"] = unknown_fraction;
  if (pose.instruments > 0 || pose.missed > 0) {
    j["pose"] = {{"ori_x", pose.ori_x},
                 {"ori_y", pose.ori_y},
                 {"angle", pose.angle},
                 {"tip_x", pose.tip_x},
                 {"tip_y", pose.tip_y},
                 {"tip_z", pose.tip_z},
                 {"instruments", pose.instruments},
                 {"missed", pose.missed}};
  }
  j["skipped"] = skipped;
  return j.dump(1) + "\n";
}

}  // namespace endoscale
