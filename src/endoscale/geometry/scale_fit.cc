#include "endoscale/geometry/scale_fit.h"

#include <algorithm>
#include <cmath>

#include "endoscale/core/errors.h"
#include "endoscale/core/statistics.h"

namespace endoscale {
namespace {

struct Point {
  double f, d, w;
};

// Weighted least squares of d = eta f + gamma (affine) or d = eta f (scale only), with the
// per-point weights w * extra[i].
bool SolveWeighted(const std::vector<Point>& pts, const std::vector<double>& extra, bool affine,
                   double& eta, double& gamma) {
  double sw = 0, sf = 0, sd = 0, sff = 0, sfd = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    const double w = pts[i].w * extra[i];
    sw += w;
    sf += w * pts[i].f;
    sd += w * pts[i].d;
    sff += w * pts[i].f * pts[i].f;
    sfd += w * pts[i].f * pts[i].d;
  }
  if (!affine) {
    if (!(sff > 0)) return false;
    eta = sfd / sff;
    gamma = 0;
    return std::isfinite(eta);
  }
  const double det = sw * sff - sf * sf;
  if (!(det > 1e-300)) return false;
  eta = (sw * sfd - sf * sd) / det;
  gamma = (sff * sd - sf * sfd) / det;
  return std::isfinite(eta) && std::isfinite(gamma);
}

}  // namespace

std::string_view ToString(DepthSpace space) {
  return space == DepthSpace::kDepth ? "depth" : "inverse_depth";
}

std::string_view ToString(ScaleModel model) {
  return model == ScaleModel::kAffine ? "affine" : "scale_only";
}

void ScaleFitOptions::Check() const {
  if (min_samples < 2) throw InputError("ScaleFitOptions", "min_samples must be >= 2");
  if (!(min_relative_spread >= 0)) {
    throw InputError("ScaleFitOptions", "min_relative_spread must be >= 0");
  }
  if (!(huber_k > 0)) throw InputError("ScaleFitOptions", "huber_k must be > 0");
  if (irls_iterations < 0) throw InputError("ScaleFitOptions", "irls_iterations must be >= 0");
}

double ScaleFit::MetricDepth(double relative) const {
  double z = 0;
  if (space == DepthSpace::kDepth) {
    z = (relative - gamma) / eta;
  } else {
    const double shifted = relative - gamma;
    z = shifted > 0 ? eta / shifted : 0;
  }
  return (std::isfinite(z) && z > 0) ? z : 0;
}

Expected<ScaleFit> FitScale(const std::vector<ScaleSample>& samples,
                            const ScaleFitOptions& options) {
  options.Check();
  std::vector<Point> pts;
  pts.reserve(samples.size());
  for (const auto& s : samples) {
    if (!(s.weight > 0) || !(s.metric_depth_mm > 0) || !std::isfinite(s.relative) ||
        !std::isfinite(s.metric_depth_mm)) {
      continue;
    }
    const double f =
        options.space == DepthSpace::kDepth ? s.metric_depth_mm : 1 / s.metric_depth_mm;
    pts.push_back({f, s.relative, s.weight});
  }
  const int n = static_cast<int>(pts.size());
  if (n < options.min_samples) {
    return Fail(Status::kInsufficientData, std::to_string(n) + " usable scale samples (need " +
                                               std::to_string(options.min_samples) + ")");
  }

  ScaleFit fit;
  fit.space = options.space;
  fit.samples = n;
  std::vector<double> fs(n);
  for (int i = 0; i < n; ++i) fs[i] = pts[i].f;
  const double median_f = Quantile(fs, 0.5);
  fit.relative_spread = (Quantile(fs, 0.9) - Quantile(fs, 0.1)) / median_f;
  bool affine = fit.relative_spread >= options.min_relative_spread;
  if (!affine) {
    fit.note = "samples span " + std::to_string(100 * fit.relative_spread) + " % of their " +
               std::string(options.space == DepthSpace::kDepth ? "depth" : "inverse depth") +
               " (need " + std::to_string(100 * options.min_relative_spread) +
               " %) to separate eta from gamma: scale-only fit";
  }
  fit.model = affine ? ScaleModel::kAffine : ScaleModel::kScaleOnly;

  std::vector<double> robust_w(n, 1.0);
  if (!SolveWeighted(pts, robust_w, affine, fit.eta, fit.gamma)) {
    return Fail(Status::kDegenerate, "scale normal equations are singular");
  }
  double sigma = 0;
  std::vector<double> abs_r(n);
  auto update_residuals = [&]() {
    for (int i = 0; i < n; ++i) abs_r[i] = std::abs(pts[i].d - fit.eta * pts[i].f - fit.gamma);
    sigma = 1.4826 * Quantile(abs_r, 0.5);
  };
  update_residuals();
  if (options.estimator == ScaleEstimator::kRobust) {
    for (int iter = 0; iter < options.irls_iterations && sigma > 0; ++iter) {
      const double c = options.huber_k * sigma;
      for (int i = 0; i < n; ++i) robust_w[i] = abs_r[i] <= c ? 1.0 : c / abs_r[i];
      double eta = 0, gamma = 0;
      if (!SolveWeighted(pts, robust_w, affine, eta, gamma)) break;
      const bool converged = std::abs(eta - fit.eta) <= 1e-12 * std::abs(fit.eta) &&
                             std::abs(gamma - fit.gamma) <= 1e-12 * (std::abs(fit.gamma) + 1e-300);
      fit.eta = eta;
      fit.gamma = gamma;
      update_residuals();
      if (converged) break;
    }
  }
  if (!(fit.eta > 0)) {
    return Fail(Status::kDegenerate,
                "fitted eta = " + std::to_string(fit.eta) +
                    " is not positive: the relative map does not grow with " +
                    (options.space == DepthSpace::kDepth ? "depth" : "inverse depth"));
  }
  double sum_r2 = 0;
  int inliers = 0;
  for (int i = 0; i < n; ++i) {
    if (sigma == 0 || abs_r[i] <= 3 * sigma) {
      sum_r2 += abs_r[i] * abs_r[i];
      ++inliers;
    }
  }
  fit.inliers = inliers;
  fit.residual = inliers > 0 ? std::sqrt(sum_r2 / inliers) : 0;
  return fit;
}

}  // namespace endoscale
