#pragma once

#include <string>
#include <vector>

#include "endoscale/metrics/depth_metrics.h"

namespace endoscale {

// A predicted depth map and its ground truth, matched by their path relative to the two roots
// without the ".depth.tiff" suffix ("seq_000/000012"), so that the frames of several
// sequences, which share file names, stay apart.
struct DepthPair {
  std::string key;
  std::string pred_depth, gt_depth;    // <key>.depth.tiff under each root
  std::string pred_record, gt_record;  // <key>.json beside them, or empty when absent
};

// Every <key>.depth.tiff under `pred_root` (recursively) that has a ground truth of the same key
// under `gt_root`, sorted by key. When no key matches and every stem is unique on both sides,
// matches by stem instead (a flat `run` output against one sequence's folder). Throws
// InputError naming the directory when either is missing or nothing matches.
std::vector<DepthPair> MatchDepthFiles(const std::string& pred_root, const std::string& gt_root);

// Whether `root` (a folder, searched recursively) holds any <key>.depth.tiff that
// MatchDepthFiles would consider; false when it is not a folder.
bool HasDepthFiles(const std::string& root);

// Mean and standard deviation (population, ddof = 0) over frames of each metric.
struct MetricsSummary {
  DepthMetrics mean, std;
  int frames = 0;
};

// Pose errors over matched instruments (means; each predicted instrument with a tip is matched
// to the ground-truth instrument whose axis is closest in angle, each at most once).
struct PoseSummary {
  double ori_x = 0, ori_y = 0, angle = 0, tip_x = 0, tip_y = 0, tip_z = 0;
  int instruments = 0;  // matched pairs counted
  int missed = 0;       // ground-truth instruments no prediction was matched to
};

struct DepthEvaluation {
  MetricsSummary median_scaled, metric;
  double ratio_mean = 0, ratio_std = 0;  // the median-scaling ratios over frames
  double unknown_fraction = 0;           // of valid ground-truth pixels, left unknown
  PoseSummary pose;                      // when both sides have per-frame records
  std::vector<std::string> skipped;      // "key: reason" for frames with no counted pixel
  std::string ToJson() const;            // the JSON of `endoscale eval --json`
};

// Compares each pair (depth in mm, float32 TIFF; 0 = unknown) over the pixels with
// 0 < gt <= max_depth_mm and pred > 0: the metrics of depth_metrics.h per frame with and
// without per-frame median scaling, then their means and stds over frames. Pose errors come
// from the records: `run`'s per-frame JSON (instruments[].axis_direction, tip_mm) against the
// dataset's (instruments[].axis_direction, tip_mm). Throws InputError for unreadable files or
// a size mismatch, naming the file.
DepthEvaluation EvaluateDepth(const std::vector<DepthPair>& pairs, double max_depth_mm = 150);

// The pose errors of one pair's records (means over its matched instruments), as EvaluateDepth
// counts them. Throws InputError for a record that cannot be read.
PoseSummary FramePoseErrors(const DepthPair& pair);

}  // namespace endoscale
