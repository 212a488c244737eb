#include "endoscale/geometry/line2d.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "endoscale/core/errors.h"

namespace endoscale {

Line2 Line2::FromHomogeneous(const Eigen::Vector3d& l) {
  const double norm = l.head<2>().norm();
  ENDOSCALE_CHECK(norm > 0 && std::isfinite(norm), "not a line: " << l.transpose());
  return Line2{l / norm};
}

Line2 Line2::Through(const Eigen::Vector2d& p, const Eigen::Vector2d& q) {
  return FromHomogeneous(p.homogeneous().cross(q.homogeneous()));
}

double Line2::SignedDistance(const Eigen::Vector2d& p) const {
  return coeffs.head<2>().dot(p) + coeffs.z();
}

Line2 Line2::OrientedTowards(const Eigen::Vector2d& p) const {
  return SignedDistance(p) >= 0 ? *this : Line2{-coeffs};
}

Line2 LineFit::Perturbed(double d_theta, double d_rho) const {
  const double c = std::cos(d_theta), s = std::sin(d_theta);
  const Eigen::Vector2d n0 = line.Normal();
  const Eigen::Vector2d n(c * n0.x() - s * n0.y(), s * n0.x() + c * n0.y());
  const Eigen::Vector2d on_line = centroid - line.SignedDistance(centroid) * n0 + d_rho * n;
  return Line2{Eigen::Vector3d(n.x(), n.y(), -n.dot(on_line))};
}

void LineFitOptions::Check() const {
  if (ransac_iterations < 0) throw InputError("LineFitOptions", "ransac_iterations must be >= 0");
  if (!(ransac_threshold > 0)) throw InputError("LineFitOptions", "ransac_threshold must be > 0");
  if (irls_iterations < 0) throw InputError("LineFitOptions", "irls_iterations must be >= 0");
  if (!(sigma_floor > 0)) throw InputError("LineFitOptions", "sigma_floor must be > 0");
  if (min_points < 2) throw InputError("LineFitOptions", "min_points must be >= 2");
  if (!(max_scale_growth == 0 || max_scale_growth >= 1)) {
    throw InputError("LineFitOptions", "max_scale_growth must be 0 (off) or >= 1");
  }
}

namespace {

// Fills the fit statistics of `fit` from the points flagged in fit.inliers.
void FinishFit(const std::vector<Eigen::Vector2d>& points, double sigma_floor, LineFit& fit) {
  const Eigen::Vector2d dir = fit.line.Direction();
  double sum_r2 = 0, sum_t = 0, sum_t2 = 0, t_min = INFINITY, t_max = -INFINITY;
  int n = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    if (!fit.inliers[i]) continue;
    const double r = fit.line.SignedDistance(points[i]);
    const double t = dir.dot(points[i]);
    sum_r2 += r * r;
    sum_t += t;
    sum_t2 += t * t;
    t_min = std::min(t_min, t);
    t_max = std::max(t_max, t);
    ++n;
  }
  fit.num_inliers = n;
  if (n > 0) {
    // Rotations of the line (var_theta) are about the inliers' centroid, on the line.
    const double t_mean = sum_t / n;
    const Eigen::Vector2d foot = -fit.line.coeffs.z() * fit.line.Normal();
    fit.centroid = foot + t_mean * dir;
  }
  fit.rms_residual = n > 0 ? std::sqrt(sum_r2 / n) : 0;
  fit.extent = n > 0 ? t_max - t_min : 0;
  // Two parameters are fitted: divide by n - 2 for an unbiased variance.
  const double sigma_raw = n > 2 ? std::sqrt(sum_r2 / (n - 2)) : fit.rms_residual;
  fit.sigma = std::max(sigma_raw, sigma_floor);
  const double spread_t2 = n > 0 ? sum_t2 - sum_t * sum_t / n : 0;
  fit.var_rho = n > 0 ? fit.sigma * fit.sigma / n : INFINITY;
  fit.var_theta = spread_t2 > 0 ? fit.sigma * fit.sigma / spread_t2 : INFINITY;
}

}  // namespace

Expected<LineFit> FitLineTls(const std::vector<Eigen::Vector2d>& points,
                             const std::vector<double>& weights) {
  ENDOSCALE_CHECK(weights.empty() || weights.size() == points.size(),
                  "weights: " << weights.size() << " for " << points.size() << " points");
  double w_sum = 0;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  int n_positive = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    if (w <= 0) continue;
    w_sum += w;
    mean += w * points[i];
    ++n_positive;
  }
  if (n_positive < 2) return Fail(Status::kInsufficientData, "fewer than 2 points for a line");
  mean /= w_sum;
  Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
  for (size_t i = 0; i < points.size(); ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    if (w <= 0) continue;
    const Eigen::Vector2d d = points[i] - mean;
    scatter += w * d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(scatter);
  if (!(eig.eigenvalues()(1) > 0)) {
    return Fail(Status::kInsufficientData, "all points coincide: no line");
  }
  // The normal is the eigenvector of the smallest eigenvalue (eigenvalues are ascending).
  const Eigen::Vector2d normal = eig.eigenvectors().col(0).normalized();
  LineFit fit;
  fit.line = Line2{Eigen::Vector3d(normal.x(), normal.y(), -normal.dot(mean))};
  fit.centroid = mean;
  fit.inliers.assign(points.size(), 0);
  for (size_t i = 0; i < points.size(); ++i) {
    fit.inliers[i] = (weights.empty() || weights[i] > 0) ? 1 : 0;
  }
  FinishFit(points, 1e-12, fit);
  return fit;
}

namespace {

// Tukey-biweight IRLS from a start fit: each iteration takes the MAD of the current inliers'
// residuals (about zero, the line's own centre) as the scale, c = 4.685 sigma. With hold_scale
// the scale may shrink from one iteration to the next but never grow.
struct IrlsResult {
  LineFit fit;
  double sigma = 0;        // the last iteration's scale
  double start_sigma = 0;  // the first iteration's: the RANSAC inliers' MAD
};

IrlsResult TukeyIrls(const std::vector<Eigen::Vector2d>& points, std::vector<double> weights,
                     LineFit fit, const LineFitOptions& options, bool hold_scale) {
  const int n = static_cast<int>(points.size());
  IrlsResult out;
  out.sigma = out.start_sigma = options.ransac_threshold;  // without iterations
  double sigma_limit = std::numeric_limits<double>::infinity();
  std::vector<double> abs_residuals(n);
  for (int iter = 0; iter < options.irls_iterations; ++iter) {
    for (int i = 0; i < n; ++i) abs_residuals[i] = std::abs(fit.line.SignedDistance(points[i]));
    std::vector<double> inlier_residuals;
    for (int i = 0; i < n; ++i) {
      if (weights[i] > 0) inlier_residuals.push_back(abs_residuals[i]);
    }
    if (inlier_residuals.empty()) break;
    auto mid = inlier_residuals.begin() + inlier_residuals.size() / 2;
    std::nth_element(inlier_residuals.begin(), mid, inlier_residuals.end());
    out.sigma = std::min(std::max(1.4826 * *mid, options.sigma_floor), sigma_limit);
    if (iter == 0) out.start_sigma = out.sigma;
    if (hold_scale) sigma_limit = out.sigma;
    const double c = 4.685 * out.sigma;
    for (int i = 0; i < n; ++i) {
      const double u = abs_residuals[i] / c;
      weights[i] = u < 1 ? (1 - u * u) * (1 - u * u) : 0.0;
    }
    auto refit = FitLineTls(points, weights);
    if (!refit) break;
    fit = std::move(*refit);
  }
  out.fit = std::move(fit);
  return out;
}

}  // namespace

Expected<LineFit> FitLineRobust(const std::vector<Eigen::Vector2d>& points,
                                const LineFitOptions& options) {
  options.Check();
  const int n = static_cast<int>(points.size());
  if (n < options.min_points) {
    return Fail(Status::kInsufficientData, "only " + std::to_string(n) + " edge points (need " +
                                               std::to_string(options.min_points) + ")");
  }

  // RANSAC start: the pair whose line gathers the most points within the threshold.
  Line2 best_line;
  int best_count = -1;
  std::mt19937_64 rng(options.seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  for (int it = 0; it < options.ransac_iterations; ++it) {
    const int i = pick(rng), j = pick(rng);
    if (i == j || (points[i] - points[j]).norm() < 1e-9) continue;
    const Line2 candidate = Line2::Through(points[i], points[j]);
    int count = 0;
    for (const auto& p : points) {
      count += std::abs(candidate.SignedDistance(p)) < options.ransac_threshold ? 1 : 0;
    }
    if (count > best_count) {
      best_count = count;
      best_line = candidate;
    }
  }
  std::vector<double> weights(n, 1.0);
  if (best_count > 0) {
    for (int i = 0; i < n; ++i) {
      weights[i] = std::abs(best_line.SignedDistance(points[i])) < options.ransac_threshold;
    }
  }
  auto start = FitLineTls(points, weights);
  if (!start) return start;

  IrlsResult irls = TukeyIrls(points, weights, *start, options, /*hold_scale=*/false);
  // A scale that ran away: a second structure parallel to the edge and a few pixels off it (a
  // sleeve's step, the narrower part past it, a clevis that lines up with the shaft) entered at
  // the Tukey cut-off, widened the MAD, widened the cut-off and was taken in whole, the line
  // tilted between the two (a real sleeved shaft: about 1.2 -> 6.7 px). Then the fit is made again
  // with the scale held to the start's, so that only the main structure stays in.
  const bool scale_held =
      options.max_scale_growth > 0 && irls.sigma > options.max_scale_growth * irls.start_sigma;
  if (scale_held) irls = TukeyIrls(points, weights, *start, options, /*hold_scale=*/true);
  auto fit = Expected<LineFit>(std::move(irls.fit));
  const double sigma = irls.sigma;
  fit->scale_held = scale_held;

  fit->inliers.assign(n, 0);
  for (int i = 0; i < n; ++i) {
    fit->inliers[i] = std::abs(fit->line.SignedDistance(points[i])) < 3 * sigma ? 1 : 0;
  }
  FinishFit(points, options.sigma_floor, *fit);
  if (fit->num_inliers < options.min_points) {
    return Fail(Status::kInsufficientData,
                "only " + std::to_string(fit->num_inliers) + " edge points agree on a line");
  }
  return fit;
}

}  // namespace endoscale
