#include "endoscale/pose/finish_change_tip.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "endoscale/core/errors.h"
#include "endoscale/core/statistics.h"

namespace endoscale {

void FinishChangeOptions::Check() const {
  const auto positive = [](double v, const char* name) {
    if (!(v > 0)) throw InputError("FinishChangeOptions", std::string(name) + " must be > 0");
  };
  positive(search_mm, "search_mm");
  positive(min_step_grey, "min_step_grey");
  positive(min_step_ratio, "min_step_ratio");
  positive(window_mm, "window_mm");
  if (!(min_collar_mm >= 0 && min_collar_mm < search_mm)) {
    throw InputError("FinishChangeOptions", "min_collar_mm must be in [0, search_mm)");
  }
}

namespace {

constexpr double kPi = 3.14159265358979323846;

// Bilinear grey value at a distorted pixel, nullopt outside the image.
std::optional<double> GreyAt(const cv::Mat& gray, const Eigen::Vector2d& px) {
  const double u = px.x(), v = px.y();
  if (!(u >= 0 && v >= 0 && u <= gray.cols - 1.0 && v <= gray.rows - 1.0)) return std::nullopt;
  const int u0 = std::min(static_cast<int>(u), gray.cols - 2),
            v0 = std::min(static_cast<int>(v), gray.rows - 2);
  const double fu = u - u0, fv = v - v0;
  const float* r0 = gray.ptr<float>(v0);
  const float* r1 = gray.ptr<float>(v0 + 1);
  return (1 - fv) * ((1 - fu) * r0[u0] + fu * r0[u0 + 1]) +
         fv * ((1 - fu) * r1[u0] + fu * r1[u0 + 1]);
}

// The median grey of 7 points across the visible half of the cylinder's cross-section at
// axial coordinate s (within 60 deg of the side facing the camera); nullopt when the section
// is behind the camera or leaves the image.
std::optional<double> SectionGrey(const CylinderAxis& axis, const Camera& camera,
                                  const cv::Mat& gray, double s) {
  const Eigen::Vector3d centre = axis.point + s * axis.direction;
  Eigen::Vector3d towards_camera = -centre - (-centre).dot(axis.direction) * axis.direction;
  if (towards_camera.norm() < 1e-9 || centre.z() <= axis.radius_mm) return std::nullopt;
  towards_camera.normalize();
  const Eigen::Vector3d sideways = axis.direction.cross(towards_camera);
  std::vector<double> greys;
  for (int k = -3; k <= 3; ++k) {
    const double theta = k * (kPi / 3) / 3;  // -60 .. 60 deg
    const Eigen::Vector3d p =
        centre + axis.radius_mm * (std::cos(theta) * towards_camera + std::sin(theta) * sideways);
    const auto g = GreyAt(gray, camera.ProjectToPixel(p));
    if (!g) return std::nullopt;
    greys.push_back(*g);
  }
  return Median(greys);
}

}  // namespace

std::optional<double> FinishChange(const CylinderAxis& axis, const Camera& camera,
                                   const cv::Mat& gray, double s_edge,
                                   const FinishChangeOptions& options) {
  // Steps of about one pixel, from the image scale at the edges' end.
  const Eigen::Vector3d end = axis.point + s_edge * axis.direction;
  if (end.z() <= axis.radius_mm) return std::nullopt;
  const double px_per_mm =
      (camera.ProjectToPixel(end + axis.direction) - camera.ProjectToPixel(end)).norm();
  if (!(px_per_mm > 0.05)) return std::nullopt;  // the axis points at the camera
  const double step_mm = 1 / px_per_mm;
  std::vector<double> profile;  // from the edges' end (index 0) towards the proximal shaft
  for (double ds = 0; ds <= options.search_mm; ds += step_mm) {
    const auto g = SectionGrey(axis, camera, gray, s_edge + ds);
    if (!g) break;
    profile.push_back(*g);
  }
  const int n = static_cast<int>(profile.size());
  const int window = std::max(3, static_cast<int>(std::ceil(options.window_mm / step_mm)));
  const int min_collar =
      std::max(window, static_cast<int>(std::ceil(options.min_collar_mm / step_mm)));
  if (n < min_collar + window) return std::nullopt;
  // The profile's noise from one sample to the next: a ramp of light along the metal (which
  // two levels would fit badly) hardly raises it, a step of finish stands out from it.
  std::vector<double> differences;
  for (int i = 1; i < n; ++i) differences.push_back(std::abs(profile[i] - profile[i - 1]));
  const double noise = std::max(1.0, 1.4826 * Median(differences));
  const auto median_of = [&](int from, int to) {
    return Median(std::vector<double>(profile.begin() + from, profile.begin() + to));
  };
  int best = -1;
  double best_step = 0;
  for (int c = min_collar; c + window <= n; ++c) {
    const double step = std::abs(median_of(c, c + window) - median_of(c - window, c));
    if (step > best_step) {
      best = c;
      best_step = step;
    }
  }
  if (best < 0 || best_step < options.min_step_grey || best_step < options.min_step_ratio * noise) {
    return std::nullopt;
  }
  return s_edge + best * step_mm;
}

}  // namespace endoscale
