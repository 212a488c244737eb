#include "endoscale/record/frame_record.h"

#include <fstream>
#include <nlohmann/json.hpp>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

using nlohmann::json;

// A parse error: its key's path within the record ("instruments[1].tip_mm") and what is wrong.
struct RecordError {
  std::string key, message;
};

[[noreturn]] void Bad(const std::string& key, const std::string& message) {
  throw RecordError{key, message};
}

std::string Child(const std::string& key, const std::string& name) {
  return key.empty() ? name : key + "." + name;
}

const json& At(const json& j, const std::string& key, const std::string& name) {
  if (!j.is_object()) Bad(key, "is not an object");
  const auto it = j.find(name);
  if (it == j.end()) Bad(Child(key, name), "is missing");
  return *it;
}

double Number(const json& j, const std::string& key) {
  if (!j.is_number()) Bad(key, "is not a number");
  return j.get<double>();
}

int Integer(const json& j, const std::string& key) {
  if (!j.is_number_integer()) Bad(key, "is not an integer");
  return j.get<int>();
}

bool Boolean(const json& j, const std::string& key) {
  if (!j.is_boolean()) Bad(key, "is not true or false");
  return j.get<bool>();
}

std::string Text(const json& j, const std::string& key) {
  if (!j.is_string()) Bad(key, "is not a string");
  return j.get<std::string>();
}

template <int N>
Eigen::Matrix<double, N, 1> Vector(const json& j, const std::string& key) {
  if (!j.is_array() || j.size() != N)
    Bad(key, "is not an array of " + std::to_string(N) + " numbers");
  Eigen::Matrix<double, N, 1> v;
  for (int i = 0; i < N; ++i) v(i) = Number(j[i], key + "[" + std::to_string(i) + "]");
  return v;
}

template <typename Derived>
json Array(const Eigen::MatrixBase<Derived>& v) {
  json out = json::array();
  for (int i = 0; i < v.size(); ++i) out.push_back(v(i));
  return out;
}

// Reads an optional key: absent or null gives nullopt.
template <typename Parse>
auto Optional(const json& j, const std::string& key, const std::string& name, Parse parse)
    -> std::optional<decltype(parse(j, key))> {
  const auto it = j.find(name);
  if (it == j.end() || it->is_null()) return std::nullopt;
  return parse(*it, Child(key, name));
}

// The enum whose ToString is `text`, among `values`.
template <typename Enum, size_t N>
Enum FromName(const json& j, const std::string& key, const std::array<Enum, N>& values) {
  const std::string text = Text(j, key);
  std::string names;
  for (Enum v : values) {
    if (text == ToString(v)) return v;
    names += std::string(names.empty() ? "" : ", ") + std::string(ToString(v));
  }
  Bad(key, "is \"" + text + "\", none of " + names);
}

constexpr std::array<Status, 5> kStatuses = {Status::kOk, Status::kNoTool, Status::kDegenerate,
                                             Status::kInsufficientData, Status::kInconsistent};
constexpr std::array<FrameStatus, 7> kFrameStatuses = {
    FrameStatus::kOk,           FrameStatus::kNoTool,
    FrameStatus::kDegenerate,   FrameStatus::kInsufficientData,
    FrameStatus::kInconsistent, FrameStatus::kNoScale,
    FrameStatus::kError};
constexpr std::array<TipSource, 4> kTipSources = {TipSource::kRim, TipSource::kEdgeEnd,
                                                  TipSource::kFinishChange, TipSource::kNone};
constexpr std::array<EdgeSource, 2> kEdgeSources = {EdgeSource::kMask, EdgeSource::kImage};
constexpr std::array<ScaleSource, 3> kScaleSources = {ScaleSource::kThisFrame,
                                                      ScaleSource::kCarried, ScaleSource::kNone};
constexpr std::array<DepthSpace, 2> kSpaces = {DepthSpace::kDepth, DepthSpace::kInverseDepth};
constexpr std::array<ScaleModel, 2> kModels = {ScaleModel::kScale, ScaleModel::kAffine};

template <typename T, typename Parse>
std::vector<T> List(const json& j, const std::string& key, Parse parse) {
  if (!j.is_array()) Bad(key, "is not an array");
  std::vector<T> out;
  for (size_t i = 0; i < j.size(); ++i)
    out.push_back(parse(j[i], key + "[" + std::to_string(i) + "]"));
  return out;
}

// --- instruments -------------------------------------------------------------------------

json QualityJson(const InstrumentQualityRecord& q) {
  json j = {
      {"angular_width_deg", q.angular_width_deg},
      {"direction_std_deg", q.direction_std_deg},
      {"tip_std_mm", Array(q.tip_std_mm)},
      {"edge_rms_px", {q.edge_rms_px[0], q.edge_rms_px[1]}},
      {"edge_inliers", {q.edge_inliers[0], q.edge_inliers[1]}},
      {"refined_on_image", q.refined_on_image},
      {"edges_from", {ToString(q.edges_from[0]), ToString(q.edges_from[1])}},
      {"silhouette_fill", q.silhouette_fill ? json(*q.silhouette_fill) : json(nullptr)},
      {"shaft_depth_disagreement",
       q.shaft_depth_disagreement ? json(*q.shaft_depth_disagreement) : json(nullptr)},
      {"tip_alternative_distal_mm",
       q.tip_alternative_distal_mm ? json(*q.tip_alternative_distal_mm) : json(nullptr)},
  };
  if (q.image_edges) {
    json edges = json::array();
    for (const auto& e : *q.image_edges) {
      edges.push_back(e ? json{{"coverage", e->coverage},
                               {"disagreement_px", e->disagreement_px},
                               {"rms_px", e->rms_px}}
                        : json(nullptr));
    }
    j["image_edges"] = edges;
  }
  return j;
}

InstrumentQualityRecord QualityFromJson(const json& j, const std::string& key) {
  InstrumentQualityRecord q;
  q.angular_width_deg = Number(At(j, key, "angular_width_deg"), Child(key, "angular_width_deg"));
  q.direction_std_deg = Number(At(j, key, "direction_std_deg"), Child(key, "direction_std_deg"));
  q.tip_std_mm = Vector<3>(At(j, key, "tip_std_mm"), Child(key, "tip_std_mm"));
  const Eigen::Vector2d rms = Vector<2>(At(j, key, "edge_rms_px"), Child(key, "edge_rms_px"));
  q.edge_rms_px = {rms.x(), rms.y()};
  const json& inliers = At(j, key, "edge_inliers");
  if (!inliers.is_array() || inliers.size() != 2) Bad(Child(key, "edge_inliers"), "is not a pair");
  for (int i = 0; i < 2; ++i) q.edge_inliers[i] = Integer(inliers[i], Child(key, "edge_inliers"));
  q.refined_on_image = Boolean(At(j, key, "refined_on_image"), Child(key, "refined_on_image"));
  const json& from = At(j, key, "edges_from");
  if (!from.is_array() || from.size() != 2) Bad(Child(key, "edges_from"), "is not a pair");
  for (int i = 0; i < 2; ++i)
    q.edges_from[i] = FromName(from[i], Child(key, "edges_from"), kEdgeSources);
  q.silhouette_fill = Optional(j, key, "silhouette_fill", Number);
  q.shaft_depth_disagreement = Optional(j, key, "shaft_depth_disagreement", Number);
  q.tip_alternative_distal_mm = Optional(j, key, "tip_alternative_distal_mm", Number);
  q.image_edges = Optional(j, key, "image_edges", [](const json& e, const std::string& k) {
    if (!e.is_array() || e.size() != 2) Bad(k, "is not a pair");
    std::array<std::optional<ImageEdgeRecord>, 2> out;
    for (int i = 0; i < 2; ++i) {
      if (e[i].is_null()) continue;
      const std::string ki = k + "[" + std::to_string(i) + "]";
      out[i] = ImageEdgeRecord{Number(At(e[i], ki, "coverage"), ki + ".coverage"),
                               Number(At(e[i], ki, "disagreement_px"), ki + ".disagreement_px"),
                               Number(At(e[i], ki, "rms_px"), ki + ".rms_px")};
    }
    return out;
  });
  return q;
}

json InstrumentJson(const InstrumentRecord& r) {
  json j = {{"id", r.id}, {"status", ToString(r.status)}, {"reason", r.reason}};
  if (!r.solved) return j;
  const SolvedInstrumentRecord& s = *r.solved;
  j["axis_direction"] = Array(s.axis_direction);
  j["axis_point_mm"] = Array(s.axis_point_mm);
  j["radius_mm"] = s.radius_mm;
  j["tip_mm"] = s.tip_mm ? Array(*s.tip_mm) : json(nullptr);
  j["tip_px"] = s.tip_px ? Array(*s.tip_px) : json(nullptr);
  j["tip_source"] = ToString(s.tip_source);
  j["edges_px"] = {Array(s.edges_px[0]), Array(s.edges_px[1])};
  j["quality"] = QualityJson(s.quality);
  return j;
}

InstrumentRecord InstrumentFromJson(const json& j, const std::string& key) {
  InstrumentRecord r;
  r.id = Integer(At(j, key, "id"), Child(key, "id"));
  r.status = FromName(At(j, key, "status"), Child(key, "status"), kStatuses);
  r.reason = Text(At(j, key, "reason"), Child(key, "reason"));
  if (!j.contains("axis_direction")) return r;
  SolvedInstrumentRecord s;
  s.axis_direction = Vector<3>(At(j, key, "axis_direction"), Child(key, "axis_direction"));
  s.axis_point_mm = Vector<3>(At(j, key, "axis_point_mm"), Child(key, "axis_point_mm"));
  s.radius_mm = Number(At(j, key, "radius_mm"), Child(key, "radius_mm"));
  s.tip_mm = Optional(j, key, "tip_mm", Vector<3>);
  s.tip_px = Optional(j, key, "tip_px", Vector<2>);
  s.tip_source = FromName(At(j, key, "tip_source"), Child(key, "tip_source"), kTipSources);
  const json& edges = At(j, key, "edges_px");
  if (!edges.is_array() || edges.size() != 2) Bad(Child(key, "edges_px"), "is not a pair of lines");
  for (int i = 0; i < 2; ++i) s.edges_px[i] = Vector<3>(edges[i], Child(key, "edges_px"));
  s.quality = QualityFromJson(At(j, key, "quality"), Child(key, "quality"));
  r.solved = s;
  return r;
}

json TrueInstrumentJson(const TrueInstrumentRecord& t) {
  json j = {{"tip_mm", Array(t.tip_mm)},
            {"axis_direction", Array(t.axis_direction)},
            {"radius_mm", t.radius_mm}};
  if (t.id) j["id"] = *t.id;
  if (t.roll_rad) j["roll_rad"] = *t.roll_rad;
  if (t.jaw_opening_rad) j["jaw_opening_rad"] = *t.jaw_opening_rad;
  return j;
}

TrueInstrumentRecord TrueInstrumentFromJson(const json& j, const std::string& key) {
  TrueInstrumentRecord t;
  t.id = Optional(j, key, "id", Integer);
  t.tip_mm = Vector<3>(At(j, key, "tip_mm"), Child(key, "tip_mm"));
  t.axis_direction = Vector<3>(At(j, key, "axis_direction"), Child(key, "axis_direction"));
  t.radius_mm = Number(At(j, key, "radius_mm"), Child(key, "radius_mm"));
  t.roll_rad = Optional(j, key, "roll_rad", Number);
  t.jaw_opening_rad = Optional(j, key, "jaw_opening_rad", Number);
  return t;
}

// --- run's additions -----------------------------------------------------------------------

json ScaleJson(const ScaleRecord& s) {
  json j;
  j["source"] = ToString(s.source);
  if (s.source != ScaleSource::kNone) {
    j["eta"] = s.applied.eta;
    j["gamma"] = s.applied.gamma;
    j["space"] = ToString(s.applied.space);
    j["model"] = ToString(s.applied.model);
    j["log_std"] = s.applied.log_std;
  }
  j["samples"] = s.samples;
  j["instruments"] = s.instruments;
  if (s.frame_fit) {
    const ScaleFit& f = *s.frame_fit;
    j["frame_fit"] = {{"eta", f.eta},
                      {"gamma", f.gamma},
                      {"model", ToString(f.model)},
                      {"log_std", f.log_std},
                      {"pose_log_std", f.pose_log_std},
                      {"reference_ratio", f.reference_ratio},
                      {"samples", f.samples},
                      {"instruments", f.instruments},
                      {"groups", f.groups},
                      {"residual", f.residual},
                      {"inliers", f.inliers},
                      {"relative_spread", f.relative_spread},
                      {"innovation_sigmas", s.innovation_sigmas}};
  } else {
    j["reason"] = s.failure;
  }
  j["residual"] = s.residual;
  j["outlier_rejected"] = s.outlier_rejected;
  return j;
}

ScaleRecord ScaleFromJson(const json& j, const std::string& key) {
  ScaleRecord s;
  s.source = FromName(At(j, key, "source"), Child(key, "source"), kScaleSources);
  if (s.source != ScaleSource::kNone) {
    s.applied.eta = Number(At(j, key, "eta"), Child(key, "eta"));
    s.applied.gamma = Number(At(j, key, "gamma"), Child(key, "gamma"));
    s.applied.space = FromName(At(j, key, "space"), Child(key, "space"), kSpaces);
    s.applied.model = FromName(At(j, key, "model"), Child(key, "model"), kModels);
    s.applied.log_std = Number(At(j, key, "log_std"), Child(key, "log_std"));
  }
  s.samples = Integer(At(j, key, "samples"), Child(key, "samples"));
  s.instruments = Integer(At(j, key, "instruments"), Child(key, "instruments"));
  if (j.contains("frame_fit")) {
    const std::string k = Child(key, "frame_fit");
    const json& f = At(j, key, "frame_fit");
    ScaleFit fit;
    fit.eta = Number(At(f, k, "eta"), Child(k, "eta"));
    fit.gamma = Number(At(f, k, "gamma"), Child(k, "gamma"));
    fit.space = s.applied.space;  // not written: the applied scale's
    fit.model = FromName(At(f, k, "model"), Child(k, "model"), kModels);
    fit.log_std = Number(At(f, k, "log_std"), Child(k, "log_std"));
    // Records written before the poses' share was reported have none.
    if (f.contains("pose_log_std")) {
      fit.pose_log_std = Number(At(f, k, "pose_log_std"), Child(k, "pose_log_std"));
    }
    // ...nor, before the fused map's scale was carried from the low-resolution pass, a ratio.
    if (f.contains("reference_ratio")) {
      fit.reference_ratio = Number(At(f, k, "reference_ratio"), Child(k, "reference_ratio"));
    }
    fit.samples = Integer(At(f, k, "samples"), Child(k, "samples"));
    fit.instruments = Integer(At(f, k, "instruments"), Child(k, "instruments"));
    fit.groups = Integer(At(f, k, "groups"), Child(k, "groups"));
    fit.residual = Number(At(f, k, "residual"), Child(k, "residual"));
    fit.inliers = Integer(At(f, k, "inliers"), Child(k, "inliers"));
    fit.relative_spread = Number(At(f, k, "relative_spread"), Child(k, "relative_spread"));
    s.innovation_sigmas = Number(At(f, k, "innovation_sigmas"), Child(k, "innovation_sigmas"));
    s.frame_fit = fit;
  } else {
    s.failure = Text(At(j, key, "reason"), Child(key, "reason"));
  }
  s.residual = Number(At(j, key, "residual"), Child(key, "residual"));
  s.outlier_rejected = Boolean(At(j, key, "outlier_rejected"), Child(key, "outlier_rejected"));
  return s;
}

json DepthStatsJson(const DepthStatsRecord& d) {
  json j = {{"known_fraction", d.known_fraction}};
  if (d.median) j["median"] = *d.median;
  if (d.p10) j["p10"] = *d.p10;
  if (d.p90) j["p90"] = *d.p90;
  return j;
}

DepthStatsRecord DepthStatsFromJson(const json& j, const std::string& key) {
  DepthStatsRecord d;
  d.known_fraction = Number(At(j, key, "known_fraction"), Child(key, "known_fraction"));
  d.median = Optional(j, key, "median", Number);
  d.p10 = Optional(j, key, "p10", Number);
  d.p90 = Optional(j, key, "p90", Number);
  return d;
}

json StateJson(const ScaleTrackerState& s) {
  return {{"initialised", s.initialised},
          {"log_eta", s.log_eta},
          {"variance", s.variance},
          {"gamma", s.gamma},
          {"space", ToString(s.space)},
          {"model", ToString(s.model)},
          {"consecutive_outliers", s.consecutive_outliers},
          {"carried_frames", s.carried_frames}};
}

ScaleTrackerState StateFromJson(const json& j, const std::string& key) {
  ScaleTrackerState s;
  s.initialised = Boolean(At(j, key, "initialised"), Child(key, "initialised"));
  s.log_eta = Number(At(j, key, "log_eta"), Child(key, "log_eta"));
  s.variance = Number(At(j, key, "variance"), Child(key, "variance"));
  s.gamma = Number(At(j, key, "gamma"), Child(key, "gamma"));
  s.space = FromName(At(j, key, "space"), Child(key, "space"), kSpaces);
  s.model = FromName(At(j, key, "model"), Child(key, "model"), kModels);
  s.consecutive_outliers =
      Integer(At(j, key, "consecutive_outliers"), Child(key, "consecutive_outliers"));
  s.carried_frames = Integer(At(j, key, "carried_frames"), Child(key, "carried_frames"));
  return s;
}

// Runs `parse`, turning its RecordError into an InputError naming `where` and the key.
template <typename Parse>
auto Parsed(const std::string& where, Parse parse) -> decltype(parse()) {
  try {
    return parse();
  } catch (const RecordError& e) {
    throw InputError(where,
                     "not a valid record: " + (e.key.empty() ? "it" : e.key) + " " + e.message);
  }
}

json ReadJsonFile(const std::string& path) { return ReadBoundedJson(path); }

}  // namespace

json ReadBoundedJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "cannot be read");
  // The parser is iterative, but dumping or comparing what it built recurses: a file nested
  // 10^5 deep would overflow the stack there. Records nest 5 levels.
  const json::parser_callback_t bounded = [&path](int depth, json::parse_event_t, json&) {
    if (depth > kMaxRecordJsonDepth) {
      throw InputError(path, "not a record: JSON nested deeper than " +
                                 std::to_string(kMaxRecordJsonDepth) + " levels");
    }
    return true;
  };
  try {
    return json::parse(in, bounded);
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(path, std::string("not valid JSON: ") + e.what());
  }
}

std::string_view ToString(TipSource source) {
  switch (source) {
    case TipSource::kRim:
      return "rim";
    case TipSource::kEdgeEnd:
      return "edge_end";
    case TipSource::kFinishChange:
      return "finish_change";
    case TipSource::kNone:
      return "none";
  }
  return "none";
}

const char* ToString(EdgeSource source) { return source == EdgeSource::kImage ? "image" : "mask"; }

std::string_view ToString(ScaleSource source) {
  switch (source) {
    case ScaleSource::kThisFrame:
      return "this_frame";
    case ScaleSource::kCarried:
      return "carried";
    case ScaleSource::kNone:
      return "none";
  }
  return "none";
}

std::string_view ToString(FrameStatus status) {
  switch (status) {
    case FrameStatus::kOk:
      return "ok";
    case FrameStatus::kNoTool:
      return "no_tool";
    case FrameStatus::kDegenerate:
      return "degenerate";
    case FrameStatus::kInsufficientData:
      return "insufficient_data";
    case FrameStatus::kInconsistent:
      return "inconsistent";
    case FrameStatus::kNoScale:
      return "no_scale";
    case FrameStatus::kError:
      return "error";
  }
  return "error";
}

FrameStatus ToFrameStatus(Status status) {
  switch (status) {
    case Status::kOk:
      return FrameStatus::kOk;
    case Status::kNoTool:
      return FrameStatus::kNoTool;
    case Status::kDegenerate:
      return FrameStatus::kDegenerate;
    case Status::kInsufficientData:
      return FrameStatus::kInsufficientData;
    case Status::kInconsistent:
      return FrameStatus::kInconsistent;
  }
  return FrameStatus::kError;
}

json ToJson(const FrameRecord& r) {
  json j;
  j["frame"] = r.frame;
  j["status"] = ToString(r.status);
  j["reason"] = r.reason;
  j["instruments"] = json::array();
  for (const InstrumentRecord& i : r.instruments) j["instruments"].push_back(InstrumentJson(i));
  j["timings_ms"] = json::object();
  for (const auto& [name, ms] : r.timings_ms) j["timings_ms"][name] = ms;
  if (r.scale) {
    j["scale"] = ScaleJson(*r.scale);
    j["depth_unit"] = r.scale->source == ScaleSource::kNone ? "relative" : "mm";
  }
  if (r.depth_mm) j["depth_mm"] = DepthStatsJson(*r.depth_mm);
  if (r.filter_state) j["filter_state"] = StateJson(*r.filter_state);
  if (!r.settings_json.empty()) j["settings"] = json::parse(r.settings_json);
  if (r.ground_truth) {
    j["ground_truth"] = json::array();
    for (const auto& t : *r.ground_truth) j["ground_truth"].push_back(TrueInstrumentJson(t));
  }
  return j;
}

json ToJson(const FrameTruthRecord& r) {
  json j;
  j["instruments"] = json::array();
  for (const auto& t : r.instruments) j["instruments"].push_back(TrueInstrumentJson(t));
  json pose = json::array();
  for (int row = 0; row < 4; ++row) {
    for (int col = 0; col < 4; ++col) pose.push_back(r.world_from_cam(row, col));
  }
  j["world_from_cam"] = pose;
  return j;
}

std::string RecordText(const FrameRecord& record) { return ToJson(record).dump(2) + "\n"; }
std::string RecordText(const FrameTruthRecord& record) { return ToJson(record).dump(1) + "\n"; }

FrameRecord FrameRecordFromJson(const json& j, const std::string& where) {
  return Parsed(where, [&] {
    FrameRecord r;
    r.frame = Text(At(j, "", "frame"), "frame");
    r.status = FromName(At(j, "", "status"), "status", kFrameStatuses);
    r.reason = Text(At(j, "", "reason"), "reason");
    r.instruments =
        List<InstrumentRecord>(At(j, "", "instruments"), "instruments", InstrumentFromJson);
    const json& timings = At(j, "", "timings_ms");
    if (!timings.is_object()) Bad("timings_ms", "is not an object");
    for (const auto& [name, ms] : timings.items()) {
      r.timings_ms[name] = Number(ms, "timings_ms." + name);
    }
    r.scale = Optional(j, "", "scale", ScaleFromJson);
    r.depth_mm = Optional(j, "", "depth_mm", DepthStatsFromJson);
    r.filter_state = Optional(j, "", "filter_state", StateFromJson);
    if (j.contains("settings")) {
      if (!j["settings"].is_object()) Bad("settings", "is not an object");
      r.settings_json = j["settings"].dump();
    }
    if (j.contains("ground_truth")) {
      r.ground_truth =
          List<TrueInstrumentRecord>(j["ground_truth"], "ground_truth", TrueInstrumentFromJson);
    }
    return r;
  });
}

FrameTruthRecord FrameTruthRecordFromJson(const json& j, const std::string& where) {
  return Parsed(where, [&] {
    FrameTruthRecord r;
    r.instruments =
        List<TrueInstrumentRecord>(At(j, "", "instruments"), "instruments", TrueInstrumentFromJson);
    const json& pose = At(j, "", "world_from_cam");
    if (!pose.is_array() || pose.size() != 16) Bad("world_from_cam", "is not 16 numbers");
    for (int i = 0; i < 16; ++i) r.world_from_cam(i / 4, i % 4) = Number(pose[i], "world_from_cam");
    return r;
  });
}

FrameRecord ReadFrameRecord(const std::string& path) {
  return FrameRecordFromJson(ReadJsonFile(path), path);
}

FrameTruthRecord ReadFrameTruthRecord(const std::string& path) {
  return FrameTruthRecordFromJson(ReadJsonFile(path), path);
}

}  // namespace endoscale
