#pragma once

#include <string>
#include <vector>

#include "endoscale/core/status.h"

namespace endoscale {

// In which space the network's relative output D is affine in metric depth z.
enum class DepthSpace {
  kDepth,         // D = eta * z + gamma          (a relative depth map)
  kInverseDepth,  // D = eta * (1 / z) + gamma    (a disparity map: Monodepth2, MiDaS, ...)
};
enum class ScaleModel {
  kAffine,     // eta and gamma fitted
  kScaleOnly,  // gamma = 0: the samples' depth range could not separate eta from gamma
};
enum class ScaleEstimator {
  kLeastSquares,  // closed-form weighted least squares (the paper's choice)
  kRobust,        // least squares start, then Huber IRLS with a MAD scale
};

std::string_view ToString(DepthSpace space);  // "depth", "inverse_depth"
std::string_view ToString(ScaleModel model);  // "affine", "scale_only"

struct ScaleSample {
  double relative = 0;         // the network's value D at the pixel
  double metric_depth_mm = 0;  // z from the shaft geometry, > 0
  double weight = 1;           // >= 0
};

struct ScaleFitOptions {
  DepthSpace space = DepthSpace::kInverseDepth;
  ScaleEstimator estimator = ScaleEstimator::kRobust;
  int min_samples = 8;
  // The affine fit needs samples spread in the fitted feature f (z, or 1/z): the 10-90 %
  // range of f must be at least this fraction of its median, else scale only.
  double min_relative_spread = 0.08;
  double huber_k = 1.345;  // in units of the MAD scale
  int irls_iterations = 10;
  void Check() const;  // throws InputError naming the field
};

struct ScaleFit {
  double eta = 0;
  double gamma = 0;
  DepthSpace space = DepthSpace::kInverseDepth;
  ScaleModel model = ScaleModel::kAffine;
  int samples = 0;             // samples given (weight > 0)
  int inliers = 0;             // samples whose final weight is full or near (|r| <= 3 sigma)
  double residual = 0;         // RMS of the inliers' residuals, in units of D
  double relative_spread = 0;  // the 10-90 % range of f over its median
  std::string note;            // why the model is scale-only, empty otherwise

  // Metric depth (mm) of a relative value: z = (D - gamma) / eta in depth space,
  // z = eta / (D - gamma) in inverse-depth space. Returns 0 ("unknown") where that is not a
  // positive finite depth.
  double MetricDepth(double relative) const;
};

// Fits D = eta * f(z) + gamma, f(z) = z or 1 / z, over the samples:
//   least squares: [eta gamma] = argmin sum w_i (D_i - eta f_i - gamma)^2 (closed form);
//   robust: the same, re-weighted with Huber weights of the residuals.
// When the samples' spread in f is below options.min_relative_spread, eta and gamma cannot be
// told apart: the fit falls back to scale only, eta = sum w D f / sum w f^2, gamma = 0, and
// says so in `note`.
// Fails (kInsufficientData) with fewer than options.min_samples usable samples (weight > 0,
// z > 0, finite D), and (kDegenerate) when the fitted eta is not positive (the relative map
// does not increase with f: a wrong space or a broken map).
Expected<ScaleFit> FitScale(const std::vector<ScaleSample>& samples,
                            const ScaleFitOptions& options = {});

}  // namespace endoscale
