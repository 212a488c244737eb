#include "endoscale/pose/pose_record.h"

namespace endoscale {

InstrumentRecord ToInstrumentRecord(const InstrumentPose& p) {
  InstrumentRecord r;
  r.id = p.id;
  r.status = p.status;
  r.reason = p.reason;
  if (!p.axis_solved) return r;
  SolvedInstrumentRecord s;
  s.axis_direction = p.axis.direction;
  s.axis_point_mm = p.axis.point;
  s.radius_mm = p.axis.radius_mm;
  s.tip_mm = p.tip_cam;
  s.tip_px = p.tip_px;
  s.tip_source = p.tip_source;
  s.edges_px = p.edges_ideal_px;
  InstrumentQualityRecord& q = s.quality;
  q.angular_width_deg = p.uncertainty.angular_width_deg;
  q.direction_std_deg = p.uncertainty.direction_std_deg;
  q.tip_std_mm = p.uncertainty.point_std_mm;
  q.edge_rms_px = p.edge_rms_px;
  q.edge_inliers = p.edge_inliers;
  q.refined_on_image = p.refined_on_image;
  q.edges_from = {p.edge_evidence[0].source, p.edge_evidence[1].source};
  q.silhouette_fill = p.silhouette_fill;
  q.shaft_depth_disagreement = p.shaft_depth_disagreement;
  q.tip_alternative_distal_mm = p.tip_alternative_distal_mm;
  if (p.edge_evidence[0].image_refined || p.edge_evidence[1].image_refined) {
    // What the choice of each edge's source was made on (ChooseEdgeSource).
    std::array<std::optional<ImageEdgeRecord>, 2> evidence;
    for (int i = 0; i < 2; ++i) {
      const EdgeEvidence& e = p.edge_evidence[i];
      if (e.image_refined) {
        evidence[i] = ImageEdgeRecord{e.image_coverage, e.disagreement_px, e.image_rms_px};
      }
    }
    q.image_edges = evidence;
  }
  r.solved = s;
  return r;
}

FrameRecord PoseFrameRecord(const std::string& frame, const PoseEstimate& estimate,
                            const std::map<std::string, double>& timings_ms) {
  FrameRecord r;
  r.frame = frame;
  r.status = ToFrameStatus(estimate.status);
  r.reason = estimate.reason;
  for (const InstrumentPose& p : estimate.instruments)
    r.instruments.push_back(ToInstrumentRecord(p));
  r.timings_ms = timings_ms;
  return r;
}

}  // namespace endoscale
