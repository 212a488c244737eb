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
  positive(rim_search_mm, "rim_search_mm");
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

// The finish along the axis: SectionGrey every pixel or so from s_from, towards the proximal
// shaft (`towards` +1) or the tip (-1), over at most length_mm; stops where a section leaves the
// image. The split statistics take FinishChangeOptions' window and noise as FinishChange does.
struct FinishProfile {
  std::vector<double> grey;  // index i at s_from + towards * i * step_mm
  double step_mm = 0;
  int window = 0;    // samples on either side of a split
  double noise = 1;  // the profile's noise from one sample to the next (grey levels)
  int Size() const { return static_cast<int>(grey.size()); }
  // Median of the `window` samples after the split at c, minus that of the `window` before it.
  double StepAt(int c) const {
    const auto median_of = [&](int from, int to) {
      return Median(std::vector<double>(grey.begin() + from, grey.begin() + to));
    };
    return median_of(c, c + window) - median_of(c - window, c);
  }
  bool IsChange(double step, const FinishChangeOptions& o) const {
    return std::abs(step) >= o.min_step_grey && std::abs(step) >= o.min_step_ratio * noise;
  }
  // The split in [from, to] with the largest step; -1 when the range is empty.
  int LargestStep(int from, int to) const {
    int best = -1;
    double best_step = 0;
    for (int c = std::max(from, window); c <= to && c + window <= Size(); ++c) {
      const double step = std::abs(StepAt(c));
      if (step > best_step) {
        best = c;
        best_step = step;
      }
    }
    return best;
  }
  // The first change of finish from `from` on: the largest step within a window of the first
  // split that is one (a step blurs over the window); -1 when there is none.
  int FirstChange(int from, const FinishChangeOptions& o) const {
    for (int c = std::max(from, window); c + window <= Size(); ++c) {
      if (IsChange(StepAt(c), o)) return LargestStep(c, c + window);
    }
    return -1;
  }
  // The last change of finish before `to` (exclusive of splits past it), coming from the end of
  // the profile: the largest step within a window of the last split that is one; -1 when none.
  int LastChange(int from, int to, const FinishChangeOptions& o) const {
    for (int c = std::min(to, Size() - window); c >= std::max(from, window); --c) {
      if (IsChange(StepAt(c), o)) return LargestStep(std::max(from, c - window), c);
    }
    return -1;
  }
};

// Steps of about one pixel along the axis, from the image scale at s (mm); nullopt behind the
// camera or where the axis points at it.
std::optional<double> PixelStepMm(const CylinderAxis& axis, const Camera& camera, double s) {
  const Eigen::Vector3d at = axis.point + s * axis.direction;
  if (at.z() <= axis.radius_mm) return std::nullopt;
  const double px_per_mm =
      (camera.ProjectToPixel(at + axis.direction) - camera.ProjectToPixel(at)).norm();
  if (!(px_per_mm > 0.05)) return std::nullopt;
  return 1 / px_per_mm;
}

FinishProfile SampleFinishProfile(const CylinderAxis& axis, const Camera& camera,
                                  const cv::Mat& gray, double s_from, int towards, double step_mm,
                                  double length_mm, const FinishChangeOptions& options) {
  FinishProfile profile;
  profile.step_mm = step_mm;
  for (double ds = 0; ds <= length_mm; ds += profile.step_mm) {
    const auto g = SectionGrey(axis, camera, gray, s_from + towards * ds);
    if (!g) break;
    profile.grey.push_back(*g);
  }
  profile.window = std::max(3, static_cast<int>(std::ceil(options.window_mm / profile.step_mm)));
  // A ramp of light along the metal (which two levels would fit badly) hardly raises the noise,
  // a step of finish stands out from it.
  std::vector<double> differences;
  for (int i = 1; i < profile.Size(); ++i) {
    differences.push_back(std::abs(profile.grey[i] - profile.grey[i - 1]));
  }
  if (!differences.empty()) profile.noise = std::max(1.0, 1.4826 * Median(differences));
  return profile;
}

}  // namespace

std::optional<double> FinishChange(const CylinderAxis& axis, const Camera& camera,
                                   const cv::Mat& gray, double s_edge,
                                   const FinishChangeOptions& options) {
  const auto step_mm = PixelStepMm(axis, camera, s_edge);
  if (!step_mm) return std::nullopt;
  // From the edges' end (index 0) towards the proximal shaft.
  const auto profile =
      SampleFinishProfile(axis, camera, gray, s_edge, +1, *step_mm, options.search_mm, options);
  const int min_collar = std::max(
      profile.window, static_cast<int>(std::ceil(options.min_collar_mm / profile.step_mm)));
  if (profile.Size() < min_collar + profile.window) return std::nullopt;
  // A split LastChange returns is a change: its step is the largest within a window that holds
  // one.
  const int best = profile.LastChange(min_collar, profile.Size(), options);
  if (best < 0) return std::nullopt;
  return s_edge + best * profile.step_mm;
}

std::optional<RimFinishCheck> CheckRimFinish(const CylinderAxis& axis, const Camera& camera,
                                             const cv::Mat& gray, double s_rim,
                                             const FinishChangeOptions& options) {
  const auto step_mm = PixelStepMm(axis, camera, s_rim);
  if (!step_mm) return std::nullopt;
  // From a window's length of shaft proximal of the rim towards the tip: index `rim` is the rim.
  const int rim = std::max(3, static_cast<int>(std::ceil(options.window_mm / *step_mm)));
  const double shaft_mm = rim * *step_mm;
  const auto profile = SampleFinishProfile(axis, camera, gray, s_rim + shaft_mm, -1, *step_mm,
                                           shaft_mm + options.rim_search_mm, options);
  if (rim + profile.window > profile.Size()) return std::nullopt;
  RimFinishCheck check;
  check.step_grey = profile.StepAt(rim);
  check.confirmed = profile.IsChange(check.step_grey, options);
  if (check.confirmed) return check;
  // The shaft's finish runs on to the first change: past a collar from the rim, so that the
  // rim's own blur is not taken for one.
  const int min_collar = static_cast<int>(std::ceil(options.min_collar_mm / profile.step_mm));
  const int change = profile.FirstChange(rim + std::max(min_collar, profile.window), options);
  if (change >= 0) check.distal_change_axial_mm = s_rim + shaft_mm - change * profile.step_mm;
  return check;
}

}  // namespace endoscale
