#pragma once

// The per-frame JSON record of docs/DESIGN.md ("The frame record"), typed: what `pose --json`,
// `run`, `demo` and `synth`'s ground truth write, and what `run --resume`, `eval` and the
// benchmarks read back. The schema is this header: every key below is written by ToJson and
// read by FromJson, nowhere else. Camera frame of docs/DESIGN.md, lengths in mm, angles in
// degrees unless a name says otherwise; pixel fields are undistorted (ideal) pixels.

#include <Eigen/Core>
#include <array>
#include <map>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "endoscale/core/status.h"
#include "endoscale/geometry/scale_fit.h"

namespace endoscale {

// How the tip's position along the axis was found.
enum class TipSource {
  kRim,           // the visible rim of the shaft's distal end (label masks: shaft / wrist boundary)
  kEdgeEnd,       // where the straight silhouette edges stop (binary masks)
  kFinishChange,  // binary mask and image: where the shaft's finish gives way to the clevis'
  kNone,          // the distal end is out of view
};
// "rim", "edge_end", "finish_change", "none"
std::string_view ToString(TipSource source);

// Where one silhouette edge's line came from.
enum class EdgeSource {
  kMask,   // the mask's boundary line
  kImage,  // the mask's line refined on the image's intensity edge
};
const char* ToString(EdgeSource source);  // "mask", "image"

// Where a frame's scale came from.
enum class ScaleSource {
  kThisFrame,  // fitted on this frame (and filtered with the frames before it)
  kCarried,    // this frame gave none (or an outlier): the last good one
  kNone,       // no scale yet: the depth is relative only
};
std::string_view ToString(ScaleSource source);  // "this_frame", "carried", "none"

// A frame's outcome: its instruments' (Status), or what `run` adds to it.
enum class FrameStatus {
  kOk,
  kNoTool,
  kDegenerate,
  kInsufficientData,
  kInconsistent,
  kNoScale,  // `run`: an instrument was solved, but the frame gave no scale and none was carried
  kError,    // `run`: the frame could not be processed (never written as a record, only a row)
};
// "ok", "no_tool", "degenerate", "insufficient_data", "inconsistent", "no_scale", "error"
std::string_view ToString(FrameStatus status);
FrameStatus ToFrameStatus(Status status);

// What one edge's choice was made on, when the image refined it (pose/ ChooseEdgeSource).
struct ImageEdgeRecord {
  double coverage = 0;         // samples with the edge's contrast, over the samples along it
  double disagreement_px = 0;  // the image line's largest distance from the mask's, at the ends
  double rms_px = 0;           // the refined points' residual
};

// "quality" of a solved instrument.
struct InstrumentQualityRecord {
  double angular_width_deg = 0;  // the angle the shaft subtends at the camera
  double direction_std_deg = 0;  // 1 sigma of the axis direction
  Eigen::Vector3d tip_std_mm = Eigen::Vector3d::Zero();  // 1 sigma of the tip, per axis
  std::array<double, 2> edge_rms_px{};
  std::array<int, 2> edge_inliers{};
  bool refined_on_image = false;
  std::array<EdgeSource, 2> edges_from{EdgeSource::kMask, EdgeSource::kMask};
  std::optional<double> silhouette_fill;  // null: not measured
  // The depth network's change of log depth from the shaft's near half to its far half minus
  // the pose's (geometry/shaft_depth_profile.h); null: not compared (no map, too few samples,
  // an affine map).
  std::optional<double> shaft_depth_disagreement;
  // A label rim the image does not confirm: the distance (mm, along the axis towards the tip) to
  // the change of finish the image shows distal of it (pose/finish_change_tip.h CheckRimFinish),
  // where the shaft may end instead; tip_std_mm covers both places. Null otherwise.
  std::optional<double> tip_alternative_distal_mm;
  // "image_edges": present when the image refined either edge; null for an edge it did not.
  std::optional<std::array<std::optional<ImageEdgeRecord>, 2>> image_edges;
};

// A solved instrument's axis and tip (pose/instrument_pose.h InstrumentPose).
struct SolvedInstrumentRecord {
  // Unit, from the tip back along the shaft.
  Eigen::Vector3d axis_direction = Eigen::Vector3d::UnitZ();
  // The axis point closest to the camera centre.
  Eigen::Vector3d axis_point_mm = Eigen::Vector3d::Zero();
  double radius_mm = 0;
  std::optional<Eigen::Vector3d> tip_mm;  // null when the tip is out of view
  std::optional<Eigen::Vector2d> tip_px;  // distorted pixel of the tip, null as tip_mm
  TipSource tip_source = TipSource::kNone;
  // The silhouette edges as ideal-pixel lines [a, b, c]: a u + b v + c = 0, a^2 + b^2 = 1, the
  // shaft on the positive side.
  std::array<Eigen::Vector3d, 2> edges_px{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  InstrumentQualityRecord quality;
};

// One instrument of "instruments".
struct InstrumentRecord {
  int id = 0;
  Status status = Status::kOk;
  std::string reason;
  // Present when the axis was solved, even when the instrument was then refused (its status
  // says why): axis_direction, axis_point_mm, radius_mm, tip_*, edges_px, quality.
  std::optional<SolvedInstrumentRecord> solved;
};

// An instrument's true pose: "ground_truth" of the demo's pose records, "instruments" of
// `synth`'s ground-truth records.
struct TrueInstrumentRecord {
  std::optional<int> id;  // synth's instrument id
  Eigen::Vector3d tip_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis_direction = Eigen::Vector3d::UnitZ();
  double radius_mm = 0;
  std::optional<double> roll_rad, jaw_opening_rad;  // synth's
};

// "scale" of `run`'s records.
struct ScaleRecord {
  ScaleSource source = ScaleSource::kNone;
  // The scale applied to the map (the filtered one): eta, gamma, space, model and log_std;
  // written when source != kNone.
  ScaleFit applied;
  int samples = 0;      // this frame's shaft samples
  int instruments = 0;  // instruments in this frame's own fit (0 without one)
  // This frame's own fit ("frame_fit": eta, gamma, model, log_std, samples, instruments,
  // groups, residual, inliers, relative_spread), and its innovation in the filter.
  std::optional<ScaleFit> frame_fit;
  double innovation_sigmas = 0;
  double residual = 0;  // the frame fit's (0 without one)
  bool outlier_rejected = false;
  std::string failure;  // "reason": why this frame has no fit of its own (without frame_fit)
};

// "depth_mm" of `run`'s records: the metric map over the pixels with a depth (> 0).
struct DepthStatsRecord {
  double known_fraction = 0;
  std::optional<double> median, p10, p90;  // absent when no pixel has a depth
};

// The scale filter's state ("filter_state"): what a resumed run restores from the last
// finished frame's record (run/metric_depth.h ScaleTracker).
struct ScaleTrackerState {
  bool initialised = false;
  double log_eta = 0;   // the filtered log(eta)
  double variance = 0;  // its variance after the last frame (P+)
  double gamma = 0;     // affine models: smoothed with the same gain as log(eta)
  DepthSpace space = DepthSpace::kInverseDepth;
  ScaleModel model = ScaleModel::kScale;
  int consecutive_outliers = 0;
  int carried_frames = 0;  // frames since the last accepted fit
};

// One frame's record:
//   {"frame", "status", "reason", "instruments": [...], "timings_ms": {stage: ms},
//    `run` adds: "scale", "depth_unit" ("mm" or "relative"), "depth_mm", "filter_state",
//                "settings";
//    the demo adds: "ground_truth": [...]}
struct FrameRecord {
  std::string frame;
  FrameStatus status = FrameStatus::kOk;
  std::string reason;
  std::vector<InstrumentRecord> instruments;
  std::map<std::string, double> timings_ms;
  std::optional<ScaleRecord> scale;          // `run`; depth_unit follows its source
  std::optional<DepthStatsRecord> depth_mm;  // `run`, with a metric map
  std::optional<ScaleTrackerState> filter_state;
  // `run`'s settings (run/run_pipeline.cc RunSettingsJson) as compact JSON text: an open set
  // of options, compared key by key on --resume; empty when absent.
  std::string settings_json;
  std::optional<std::vector<TrueInstrumentRecord>> ground_truth;
};

// `synth`'s ground truth of a frame (datasets/synth_layout.h): {"instruments": [...],
// "world_from_cam": 4x4 row-major}.
struct FrameTruthRecord {
  std::vector<TrueInstrumentRecord> instruments;
  Eigen::Matrix4d world_from_cam = Eigen::Matrix4d::Identity();
};

nlohmann::json ToJson(const FrameRecord& record);
nlohmann::json ToJson(const FrameTruthRecord& record);
// The records' text as written to disk: FrameRecord indented by 2, FrameTruthRecord by 1,
// each with a final newline.
std::string RecordText(const FrameRecord& record);
std::string RecordText(const FrameTruthRecord& record);

// Parse a record; a missing key, a wrong type or an unknown name throws InputError naming
// `where` (a file) and the key ("instruments[1].tip_mm: ...").
FrameRecord FrameRecordFromJson(const nlohmann::json& json, const std::string& where);
FrameTruthRecord FrameTruthRecordFromJson(const nlohmann::json& json, const std::string& where);
// A JSON file as records are read: parsed with its nesting bounded at kMaxRecordJsonDepth
// (records nest 5 levels; what is built is dumped and compared recursively, and a file nested
// 10^5 deep would overflow the stack there). Throws InputError naming the file when it is
// missing, not JSON, or nested deeper.
constexpr int kMaxRecordJsonDepth = 32;
nlohmann::json ReadBoundedJson(const std::string& path);

// Read and parse a record file; throws InputError naming the file (missing, not JSON, or a
// bad record).
FrameRecord ReadFrameRecord(const std::string& path);
FrameTruthRecord ReadFrameTruthRecord(const std::string& path);

}  // namespace endoscale
