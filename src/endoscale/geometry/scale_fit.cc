#include "endoscale/geometry/scale_fit.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "endoscale/core/errors.h"
#include "endoscale/core/statistics.h"

namespace endoscale {
namespace {

struct Point {
  double f, d, w;
  int instrument, group;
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

double MadSigma(const std::vector<double>& abs_residuals) {
  return 1.4826 * Quantile(abs_residuals, 0.5);
}

// Huber M-estimate of the weighted location of `l`, started at the median (half the samples
// may be wrong) and iterated with a MAD scale; `robust_w` gets the final Huber weights.
double HuberLocation(const std::vector<double>& l, const std::vector<Point>& pts, double huber_k,
                     int iterations, std::vector<double>& robust_w) {
  const auto weighted_mean = [&](const std::vector<double>& extra) {
    double sw = 0, sl = 0;
    for (size_t i = 0; i < l.size(); ++i) {
      sw += pts[i].w * extra[i];
      sl += pts[i].w * extra[i] * l[i];
    }
    return sl / sw;
  };
  robust_w.assign(l.size(), 1.0);
  std::vector<double> abs_r(l.size());
  double mu = Median(l);
  for (int iter = 0; iter < iterations; ++iter) {
    for (size_t i = 0; i < l.size(); ++i) abs_r[i] = std::abs(l[i] - mu);
    const double c = huber_k * MadSigma(abs_r);
    if (!(c > 0)) break;  // half the samples agree exactly: the median is the answer
    for (size_t i = 0; i < l.size(); ++i) robust_w[i] = abs_r[i] <= c ? 1.0 : c / abs_r[i];
    const double next = weighted_mean(robust_w);
    const bool converged = std::abs(next - mu) <= 1e-12;
    mu = next;
    if (converged) break;
  }
  if (iterations == 0) mu = weighted_mean(robust_w);
  return mu;
}

// Weighted least-squares slope of log D against log f (1 for a proportional map).
double LogLogSlope(const std::vector<Point>& pts) {
  double sw = 0, sx = 0, sy = 0;
  for (const auto& p : pts) {
    sw += p.w;
    sx += p.w * std::log(p.f);
    sy += p.w * std::log(p.d);
  }
  const double mx = sx / sw, my = sy / sw;
  double sxx = 0, sxy = 0;
  for (const auto& p : pts) {
    const double dx = std::log(p.f) - mx;
    sxx += p.w * dx * dx;
    sxy += p.w * dx * (std::log(p.d) - my);
  }
  return sxx > 0 ? sxy / sxx : 1.0;
}

}  // namespace

std::string_view ToString(DepthSpace space) {
  return space == DepthSpace::kDepth ? "depth" : "inverse_depth";
}

std::string_view ToString(ScaleModel model) {
  return model == ScaleModel::kAffine ? "affine" : "scale";
}

std::string_view ToString(ScaleEstimator e) {
  return e == ScaleEstimator::kLeastSquares ? "least_squares" : "robust";
}

ScaleModel ParseScaleModel(const std::string& text, const std::string& what) {
  if (text == "scale") return ScaleModel::kScale;
  if (text == "affine") return ScaleModel::kAffine;
  throw OptionError(
      what,
      "must be 'scale' (D = eta f(z)) or 'affine' (D = eta f(z) + gamma), got '" + text + "'");
}

void ScaleFitOptions::Check() const {
  if (min_samples < 2) throw InputError("ScaleFitOptions", "min_samples must be >= 2");
  if (!(min_relative_spread >= 0)) {
    throw InputError("ScaleFitOptions", "min_relative_spread must be >= 0");
  }
  if (!(huber_k > 0)) throw InputError("ScaleFitOptions", "huber_k must be > 0");
  if (irls_iterations < 0) throw InputError("ScaleFitOptions", "irls_iterations must be >= 0");
  if (!(min_log_std > 0)) throw InputError("ScaleFitOptions", "min_log_std must be > 0");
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

double ClusteredMeanStd(const std::vector<double>& residuals, const std::vector<double>& weights,
                        const std::vector<int>& groups) {
  ENDOSCALE_CHECK(residuals.size() == weights.size() && residuals.size() == groups.size(),
                  "one residual, weight and group per sample");
  std::map<int, std::pair<double, double>> by_group;  // group -> (sum w, sum w r)
  for (size_t i = 0; i < residuals.size(); ++i) {
    auto& g = by_group[groups[i]];
    g.first += weights[i];
    g.second += weights[i] * residuals[i];
  }
  const double n_groups = static_cast<double>(by_group.size());
  if (n_groups < 2) return 0;
  double total_w = 0;
  for (const auto& [id, g] : by_group) total_w += g.first;
  if (!(total_w > 0)) return 0;
  // Centre on the overall weighted mean, so that the spread is the groups' disagreement.
  double mean = 0;
  for (const auto& [id, g] : by_group) mean += g.second / total_w;
  double sum = 0;
  for (const auto& [id, g] : by_group) {
    const double r_g = g.first > 0 ? g.second / g.first - mean : 0;
    sum += g.first * g.first * r_g * r_g;
  }
  return std::sqrt(n_groups / (n_groups - 1) * sum) / total_w;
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
    // The scale model is fitted in log space: a non-positive D says nothing about the scale.
    if (options.model == ScaleModel::kScale && !(s.relative > 0)) continue;
    const double f =
        options.space == DepthSpace::kDepth ? s.metric_depth_mm : 1 / s.metric_depth_mm;
    pts.push_back({f, s.relative, s.weight, s.instrument, s.group});
  }
  const int n = static_cast<int>(pts.size());
  if (n < options.min_samples) {
    return Fail(Status::kInsufficientData, std::to_string(n) + " usable scale samples (need " +
                                               std::to_string(options.min_samples) + ")");
  }

  ScaleFit fit;
  fit.space = options.space;
  fit.samples = n;
  {
    std::set<int> instruments, groups;
    for (const auto& p : pts) {
      instruments.insert(p.instrument);
      groups.insert(p.group);
    }
    fit.instruments = static_cast<int>(instruments.size());
    fit.groups = static_cast<int>(groups.size());
  }
  std::vector<double> fs(n);
  for (int i = 0; i < n; ++i) fs[i] = pts[i].f;
  const double median_f = Quantile(fs, 0.5);
  fit.relative_spread = (Quantile(fs, 0.9) - Quantile(fs, 0.1)) / median_f;
  const bool affine = options.model == ScaleModel::kAffine;
  if (affine && fit.relative_spread < options.min_relative_spread) {
    // Dropping gamma would be a silent change of model, wrong by the map's shift.
    return Fail(Status::kInsufficientData,
                "samples span " + std::to_string(100 * fit.relative_spread) + " % of their " +
                    std::string(options.space == DepthSpace::kDepth ? "depth" : "inverse depth") +
                    " (the affine model needs " +
                    std::to_string(100 * options.min_relative_spread) +
                    " % to separate eta from gamma)");
  }
  fit.model = options.model;

  if (!affine && fit.relative_spread >= options.min_relative_spread) {
    // The scale model always finds a positive eta; a map that falls as f grows (a depth map
    // read as disparity, or the reverse) shows in the slope of log D against log f.
    const double slope = LogLogSlope(pts);
    if (slope < 0) {
      return Fail(Status::kDegenerate,
                  "the relative map falls as " +
                      std::string(options.space == DepthSpace::kDepth ? "depth" : "inverse depth") +
                      " grows along the shaft (log-log slope " + std::to_string(slope) +
                      ", expected 1): is it the other kind of map (depth / disparity)?");
    }
  }
  std::vector<double> robust_w(n, 1.0);
  if (!affine && options.estimator == ScaleEstimator::kRobust) {
    std::vector<double> l(n);
    for (int i = 0; i < n; ++i) l[i] = std::log(pts[i].d) - std::log(pts[i].f);
    fit.eta = std::exp(HuberLocation(l, pts, options.huber_k, options.irls_iterations, robust_w));
    fit.gamma = 0;
  } else if (!SolveWeighted(pts, robust_w, affine, fit.eta, fit.gamma)) {
    return Fail(Status::kDegenerate, "scale normal equations are singular");
  }
  std::vector<double> abs_r(n);
  double sigma = 0;
  auto update_residuals = [&]() {
    for (int i = 0; i < n; ++i) abs_r[i] = std::abs(pts[i].d - fit.eta * pts[i].f - fit.gamma);
    sigma = MadSigma(abs_r);
  };
  update_residuals();
  if (affine && options.estimator == ScaleEstimator::kRobust) {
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

  // The uncertainty of log eta: each sample's own log scale against the fitted one, with the
  // robust weights (an outlier the fit ignored does not widen it), clustered by group.
  std::vector<double> log_r, weights;
  std::vector<int> groups;
  for (int i = 0; i < n; ++i) {
    const double shifted = pts[i].d - fit.gamma;
    if (!(shifted > 0)) continue;
    log_r.push_back(std::log(shifted) - std::log(pts[i].f) - std::log(fit.eta));
    weights.push_back(pts[i].w * robust_w[i]);
    groups.push_back(pts[i].group);
  }
  double log_std = options.min_log_std;
  if (!log_r.empty()) {
    std::vector<double> abs_log(log_r.size());
    for (size_t i = 0; i < log_r.size(); ++i) abs_log[i] = std::abs(log_r[i]);
    const double per_sample = MadSigma(abs_log) / std::sqrt(static_cast<double>(fit.groups));
    log_std = std::max({log_std, per_sample, ClusteredMeanStd(log_r, weights, groups)});
  }
  fit.log_std = log_std;
  return fit;
}

}  // namespace endoscale
