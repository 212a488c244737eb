#include "endoscale/pose/edge_end_tip.h"

#include <algorithm>
#include <vector>

#include "endoscale/core/errors.h"

namespace endoscale {

std::optional<double> StraightEdgeEnd(const CylinderAxis& axis, const Camera& camera,
                                      const ShaftEdges& edges,
                                      const std::array<LineFit, 2>& mask_fits, double max_gap_px) {
  std::optional<double> tip_s;
  for (int side = 0; side < 2; ++side) {
    const auto& pts = edges.points_ideal[side];
    ENDOSCALE_CHECK(mask_fits[side].inliers.size() == pts.size(), "one flag per edge point");
    const Eigen::Vector2d along = mask_fits[side].line.Direction();
    struct Sample {
      double s, t;  // axial coordinate (mm), position along the edge (ideal pixels)
    };
    std::vector<Sample> samples;
    for (size_t i = 0; i < pts.size(); ++i) {
      if (!mask_fits[side].inliers[i]) continue;
      if (auto closest = ClosestAxisPointToRay(axis, camera.IdealToNormalized(pts[i]))) {
        samples.push_back({axis.AxialCoordinate(*closest), along.dot(pts[i])});
      }
    }
    if (samples.size() < 10) continue;
    std::sort(samples.begin(), samples.end(),
              [](const Sample& a, const Sample& b) { return a.s > b.s; });
    // Along the edge the proximal end's t may be the larger or the smaller: follow the run in
    // whichever sense it goes.
    const double sense = samples.back().t >= samples.front().t ? 1.0 : -1.0;
    double reach_t = samples.front().t;
    size_t end = 0;
    for (size_t i = 1; i < samples.size(); ++i) {
      if (sense * (samples[i].t - reach_t) > max_gap_px) break;
      if (sense * (samples[i].t - reach_t) > 0) reach_t = samples[i].t;
      end = i;
    }
    if (end + 1 < 10) continue;  // too short a run to place a tip on
    if (!tip_s || samples[end].s < *tip_s) tip_s = samples[end].s;
  }
  return tip_s;
}

}  // namespace endoscale
