#include "endoscale/pose/rim_tip.h"

namespace endoscale {

std::vector<double> RimAxialCoordinates(const CylinderAxis& axis, const Camera& camera,
                                        const std::vector<Eigen::Vector2d>& rim_px) {
  std::vector<double> s;
  for (const auto& xy : camera.PixelsToNormalized(rim_px)) {
    if (const auto a = AxialCoordinateSeen(axis, xy)) s.push_back(*a);
  }
  return s;
}

}  // namespace endoscale
