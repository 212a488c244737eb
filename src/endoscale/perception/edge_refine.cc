#include "endoscale/perception/edge_refine.h"

#include <algorithm>
#include <cmath>

#include "endoscale/core/errors.h"

namespace endoscale {

void EdgeRefineOptions::Check() const {
  if (!(search_px > 0)) throw InputError("EdgeRefineOptions", "search_px must be > 0");
  if (!(min_contrast >= 0)) throw InputError("EdgeRefineOptions", "min_contrast must be >= 0");
  if (!(sample_step_px > 0)) throw InputError("EdgeRefineOptions", "sample_step_px must be > 0");
  if (iterations < 1) throw InputError("EdgeRefineOptions", "iterations must be >= 1");
  line_fit.Check();
}

namespace {

// Bilinear sample; NaN outside the image.
double Sample(const cv::Mat& gray, const Eigen::Vector2d& p) {
  const int u0 = static_cast<int>(std::floor(p.x())), v0 = static_cast<int>(std::floor(p.y()));
  if (u0 < 0 || v0 < 0 || u0 + 1 >= gray.cols || v0 + 1 >= gray.rows) return NAN;
  const double fu = p.x() - u0, fv = p.y() - v0;
  const float* r0 = gray.ptr<float>(v0);
  const float* r1 = gray.ptr<float>(v0 + 1);
  return (1 - fu) * (1 - fv) * r0[u0] + fu * (1 - fv) * r0[u0 + 1] + (1 - fu) * fv * r1[u0] +
         fu * fv * r1[u0 + 1];
}

// The sub-pixel edge offset along `normal_px` (unit, distorted pixels) from `origin_px`, or
// NaN if the profile shows no clear edge.
double EdgeOffset(const cv::Mat& gray, const Eigen::Vector2d& origin_px,
                  const Eigen::Vector2d& normal_px, const EdgeRefineOptions& options) {
  constexpr double kStep = 0.25;
  // Far enough from the edge that the sample is a whole pixel inside (or outside) for any edge
  // direction (a pixel reaches 0.71 px from its centre), near enough that the shading has
  // not changed much.
  constexpr double kLevelOffset = 1.25;
  const int half = static_cast<int>(std::ceil((options.search_px + 2) / kStep));
  std::vector<double> profile(2 * half + 1);
  for (int k = -half; k <= half; ++k) {
    profile[k + half] = Sample(gray, origin_px + k * kStep * normal_px);
    if (std::isnan(profile[k + half])) return NAN;
  }
  auto at = [&](double offset) -> double {
    const double idx = offset / kStep + half;
    const int i0 = static_cast<int>(std::floor(idx));
    const double f = idx - i0;
    if (i0 < 0 || i0 + 1 >= static_cast<int>(profile.size())) return NAN;
    return (1 - f) * profile[i0] + f * profile[i0 + 1];
  };
  // Steepest point within the search window (central difference over one pixel).
  double best_offset = NAN, best_slope = 0;
  for (double o = -options.search_px; o <= options.search_px + 1e-9; o += kStep) {
    const double slope = std::abs(at(o + 0.5) - at(o - 0.5));
    if (slope > best_slope) {
      best_slope = slope;
      best_offset = o;
    }
  }
  if (std::isnan(best_offset)) return NAN;
  const double inside = at(best_offset - kLevelOffset), outside = at(best_offset + kLevelOffset);
  if (std::isnan(inside) || std::isnan(outside) ||
      std::abs(outside - inside) < options.min_contrast) {
    return NAN;
  }
  // Area estimate: a camera pixel integrates the step over its footprint, so the summed
  // "inside fraction" over a window equals the distance from the window's start to the edge.
  // (The crossing of the mid level of a bilinear profile is off by up to 0.1 px when the edge
  // runs along the pixel grid; the area is not.)
  const double start = best_offset - kLevelOffset, end = best_offset + kLevelOffset;
  double inside_length = 0;
  for (double o = start; o < end - 1e-9; o += kStep) {
    const double fa = (outside - at(o)) / (outside - inside);
    const double fb = (outside - at(o + kStep)) / (outside - inside);
    inside_length += 0.5 * kStep * (std::clamp(fa, 0.0, 1.0) + std::clamp(fb, 0.0, 1.0));
  }
  return start + inside_length;
}

}  // namespace

Expected<LineFit> RefineEdgeOnImage(const cv::Mat& gray, const Camera& camera,
                                    const LineFit& edge_ideal, const EdgeRefineOptions& options) {
  options.Check();
  if (gray.type() != CV_32F) throw InputError("image", "edge refinement needs a CV_32F grey image");
  if (gray.size() != cv::Size(camera.width(), camera.height())) {
    throw InputError("image", "size differs from the calibration's");
  }
  LineFit current = edge_ideal;
  for (int iter = 0; iter < options.iterations; ++iter) {
    const Eigen::Vector2d dir = current.line.Direction();
    const Eigen::Vector2d inward = current.line.Normal();
    const double half_extent = 0.5 * current.extent;
    std::vector<Eigen::Vector2d> along_ideal;
    for (double t = -half_extent; t <= half_extent; t += options.sample_step_px) {
      along_ideal.push_back(current.centroid + t * dir);
    }
    if (along_ideal.size() < 2) return Fail(Status::kInsufficientData, "edge too short to refine");
    // The profile's direction in the distorted image: where the ideal normal maps to.
    std::vector<Eigen::Vector2d> probe_ideal;
    probe_ideal.reserve(2 * along_ideal.size());
    for (const auto& q : along_ideal) {
      probe_ideal.push_back(camera.IdealToNormalized(q));
      probe_ideal.push_back(camera.IdealToNormalized(q - inward));  // one pixel outward
    }
    const std::vector<Eigen::Vector2d> probe_px = camera.NormalizedToPixels(probe_ideal);
    std::vector<Eigen::Vector2d> refined_px;
    for (size_t i = 0; i < along_ideal.size(); ++i) {
      const Eigen::Vector2d origin = probe_px[2 * i];
      const Eigen::Vector2d outward = probe_px[2 * i + 1] - origin;
      if (!(outward.norm() > 1e-6)) continue;
      const Eigen::Vector2d n = outward.normalized();
      const double offset = EdgeOffset(gray, origin, n, options);
      if (!std::isnan(offset)) refined_px.push_back(origin + offset * n);
    }
    auto refit = FitLineRobust(camera.PixelsToIdeal(refined_px), options.line_fit);
    if (!refit) return Fail(Status::kInsufficientData, "image edge: " + refit.error().reason);
    // Oriented by a point farther inside than the search reaches: the refined line may lie up
    // to search_px inside the current one (a generous mask), and a nearer point could fall on
    // it or past it and flip the side.
    refit->line = refit->line.OrientedTowards(current.centroid + (options.search_px + 2) * inward);
    current = std::move(*refit);
  }
  return current;
}

}  // namespace endoscale
