#include "endoscale/pose/pose_record.h"

#include <nlohmann/json.hpp>

namespace endoscale {
namespace {

nlohmann::json Vec(const Eigen::VectorXd& v) {
  nlohmann::json out = nlohmann::json::array();
  for (int i = 0; i < v.size(); ++i) out.push_back(v(i));
  return out;
}

nlohmann::json InstrumentJson(const InstrumentPose& p) {
  nlohmann::json j;
  j["id"] = p.id;
  j["status"] = std::string(ToString(p.status));
  j["reason"] = p.reason;
  if (!p.axis_solved) return j;
  j["axis_direction"] = Vec(p.axis.direction);
  j["axis_point_mm"] = Vec(p.axis.point);
  j["radius_mm"] = p.axis.radius_mm;
  j["tip_mm"] = p.tip_cam ? Vec(*p.tip_cam) : nlohmann::json(nullptr);
  j["tip_px"] = p.tip_px ? Vec(*p.tip_px) : nlohmann::json(nullptr);
  j["tip_source"] = std::string(ToString(p.tip_source));
  j["edges_px"] = {Vec(p.edges_ideal_px[0]), Vec(p.edges_ideal_px[1])};
  j["quality"] = {
      {"angular_width_deg", p.uncertainty.angular_width_deg},
      {"direction_std_deg", p.uncertainty.direction_std_deg},
      {"tip_std_mm", Vec(p.uncertainty.point_std_mm)},
      {"edge_rms_px", {p.edge_rms_px[0], p.edge_rms_px[1]}},
      {"edge_inliers", {p.edge_inliers[0], p.edge_inliers[1]}},
      {"refined_on_image", p.refined_on_image},
      {"edges_from", {ToString(p.edge_evidence[0].source), ToString(p.edge_evidence[1].source)}},
      {"silhouette_fill",
       p.silhouette_fill ? nlohmann::json(*p.silhouette_fill) : nlohmann::json(nullptr)},
  };
  if (p.edge_evidence[0].image_refined || p.edge_evidence[1].image_refined) {
    // What the choice of each edge's source was made on (ChooseEdgeSource).
    nlohmann::json evidence = nlohmann::json::array();
    for (const EdgeEvidence& e : p.edge_evidence) {
      evidence.push_back(e.image_refined ? nlohmann::json{{"coverage", e.image_coverage},
                                                          {"disagreement_px", e.disagreement_px},
                                                          {"rms_px", e.image_rms_px}}
                                         : nlohmann::json(nullptr));
    }
    j["quality"]["image_edges"] = evidence;
  }
  return j;
}

}  // namespace

nlohmann::json PoseRecordJson(const std::string& frame, const PoseEstimate& estimate,
                              const std::map<std::string, double>& timings_ms) {
  nlohmann::json j;
  j["frame"] = frame;
  j["status"] = std::string(ToString(estimate.status));
  j["reason"] = estimate.reason;
  j["instruments"] = nlohmann::json::array();
  for (const auto& p : estimate.instruments) j["instruments"].push_back(InstrumentJson(p));
  j["timings_ms"] = nlohmann::json::object();
  for (const auto& [name, ms] : timings_ms) j["timings_ms"][name] = ms;
  return j;
}

}  // namespace endoscale
