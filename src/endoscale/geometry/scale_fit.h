#pragma once

#include <string>
#include <vector>

#include "endoscale/core/status.h"

namespace endoscale {

// In which space the network's relative output D is proportional (or affine) in metric depth z.
enum class DepthSpace {
  kDepth,         // D = eta * z (+ gamma)        (a relative depth map)
  kInverseDepth,  // D = eta * (1 / z) (+ gamma)  (a disparity map: Monodepth2, MiDaS, ...)
};

// What relates the relative map to metric depth: a property of the network, not of the samples.
enum class ScaleModel {
  // D = eta f(z), gamma = 0. Scale-consistent networks: Monodepth2 and the networks trained like
  // it (AF-SfMLearner and its successors), the shipped model. The default: an affine fit on one
  // shaft's short depth range extrapolates its shift to the whole scene and bends the map.
  kScale,
  // D = eta f(z) + gamma. Affine-invariant maps (MiDaS, Depth Anything: disparity up to an
  // unknown shift); only when the user declares it.
  kAffine,
};

enum class ScaleEstimator {
  kLeastSquares,  // closed-form weighted least squares in D (the paper's choice)
  kRobust,        // Huber IRLS with a MAD scale: in log eta for kScale, in D for kAffine
};

std::string_view ToString(DepthSpace space);  // "depth", "inverse_depth"
std::string_view ToString(ScaleModel model);  // "scale", "affine"
std::string_view ToString(ScaleEstimator e);  // "least_squares", "robust"
// Parses "scale" / "affine"; throws InputError naming `what` otherwise.
ScaleModel ParseScaleModel(const std::string& text, const std::string& what);

struct ScaleSample {
  double relative = 0;         // the network's value D at the pixel
  double metric_depth_mm = 0;  // z from the shaft geometry, > 0
  double weight = 1;           // >= 0
  // Samples of one group share their errors (one instrument's pose, one stretch of its shaft
  // where the network's error is smooth): the uncertainty counts groups, not pixels.
  int instrument = 0;  // index of the instrument that gave the sample
  int group = 0;       // the group (unique over instruments)
  // Where on its instrument's axis the sample lies (mm, CylinderAxis::AxialCoordinate): for the
  // pose's share of the scale's uncertainty (run/metric_depth.h PoseLogScaleStd).
  double axial_mm = 0;
};

struct ScaleFitOptions {
  DepthSpace space = DepthSpace::kInverseDepth;
  ScaleModel model = ScaleModel::kScale;
  ScaleEstimator estimator = ScaleEstimator::kRobust;
  int min_samples = 8;
  // The affine fit needs samples spread in the fitted feature f (z, or 1/z): the 10-90 %
  // range of f must be at least this fraction of its median, else it fails.
  double min_relative_spread = 0.08;
  double huber_k = 1.345;  // in units of the MAD scale
  int irls_iterations = 10;
  // The reported log-scale std is at least this: what one frame's network and pose errors
  // leave even when the shaft's samples agree (a smooth error of the map over the image does
  // not show on one shaft; a 1-group fit has no spread to measure). 0.02 covers the scale
  // errors of maps with a 3 % smooth error on rendered scenes (eval/testdata/scale_link_eval.sh).
  double min_log_std = 0.02;
  void Check() const;  // throws InputError naming the field
};

struct ScaleFit {
  double eta = 0;
  double gamma = 0;
  DepthSpace space = DepthSpace::kInverseDepth;
  ScaleModel model = ScaleModel::kScale;
  // Standard deviation of log(eta) (for kAffine: of log(eta) at fixed gamma): the largest of
  // the groups' clustered spread (ClusteredMeanStd), the samples' robust log scatter over
  // sqrt(groups), and options.min_log_std.
  double log_std = 0;
  int samples = 0;             // samples given (weight > 0)
  int inliers = 0;             // samples whose final weight is full or near (|r| <= 3 sigma)
  int instruments = 0;         // distinct instruments among the samples
  int groups = 0;              // distinct groups among the samples
  double residual = 0;         // RMS of the inliers' residuals, in units of D
  double relative_spread = 0;  // the 10-90 % range of f over its median
  // The poses' share of log_std (run/metric_depth.h PoseLogScaleStd), added in quadrature by
  // SolveFrameScale; 0 where not computed (FitScale alone, records written before it).
  double pose_log_std = 0;
  // A fit made on another map of the frame and carried to the applied one
  // (run/metric_depth.h TransferScaleToMap): the scene's median of that map over the applied
  // one, which eta and gamma were divided by; 1 for a fit made on the applied map itself.
  double reference_ratio = 1;

  // Metric depth (mm) of a relative value: z = (D - gamma) / eta in depth space,
  // z = eta / (D - gamma) in inverse-depth space. Returns 0 ("unknown") where that is not a
  // positive finite depth.
  double MetricDepth(double relative) const;
};

// Fits D = eta * f(z) (+ gamma for ScaleModel::kAffine), f(z) = z or 1 / z, over the samples.
//   kScale, robust:          log eta = Huber location of l_i = log D_i - log f_i (weights w_i);
//   kScale, least squares:   eta = sum w D f / sum w f^2;
//   kAffine, least squares:  [eta gamma] = argmin sum w_i (D_i - eta f_i - gamma)^2;
//   kAffine, robust:         the same, re-weighted with Huber weights of the residuals.
// An affine fit whose samples span less than options.min_relative_spread in f cannot tell eta
// from gamma: it fails (kInsufficientData) rather than drop gamma, which would be wrong by the
// map's shift.
// The uncertainty is ScaleFit::log_std, from the samples' log residuals.
// Fails (kInsufficientData) with fewer than options.min_samples usable samples (weight > 0,
// z > 0, finite D; and D > 0 for the scale model), and (kDegenerate) when the relative map does
// not increase with f (a wrong space or a broken map): the fitted eta is not positive, or, for
// the scale model on samples spread as the affine fit needs, log D falls with log f.
Expected<ScaleFit> FitScale(const std::vector<ScaleSample>& samples,
                            const ScaleFitOptions& options = {});

// The standard deviation of a weighted mean of `residuals` whose errors are shared within
// groups (clustered): with W_g and r_g each group's total weight and weighted mean residual,
//   var = G / (G - 1) * sum_g W_g^2 r_g^2 / (sum_g W_g)^2,
// the cluster-robust (sandwich) variance. Returns 0 with fewer than two groups (no spread to
// measure). The three vectors have one entry per sample.
double ClusteredMeanStd(const std::vector<double>& residuals, const std::vector<double>& weights,
                        const std::vector<int>& groups);

}  // namespace endoscale
