#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "endoscale/core/status.h"

namespace endoscale {

// A 2D line l . (x, y, 1) = 0 with (l0, l1) of unit length, so that l . (x, y, 1) is the signed
// distance of (x, y) from the line. The coordinates are whatever the caller works in (ideal
// pixels for fitting, normalised coordinates for the cylinder geometry).
struct Line2 {
  Eigen::Vector3d coeffs{0, 1, 0};

  static Line2 FromHomogeneous(const Eigen::Vector3d& l);  // rescales; l0 = l1 = 0 is a check
  static Line2 Through(const Eigen::Vector2d& p, const Eigen::Vector2d& q);
  double SignedDistance(const Eigen::Vector2d& p) const;
  Eigen::Vector2d Normal() const { return coeffs.head<2>(); }
  Eigen::Vector2d Direction() const { return {-coeffs.y(), coeffs.x()}; }
  // The same line with the sign chosen so that SignedDistance(p) > 0.
  Line2 OrientedTowards(const Eigen::Vector2d& p) const;
};

// Total-least-squares line fit result. The line's uncertainty is given in the parametrisation
// (theta, rho) about the centroid of the inliers: theta rotates the line about the centroid,
// rho shifts it along its normal. For N inliers with independent isotropic residuals of std
// sigma and along-line coordinates t_i about the centroid,
//   var(rho) = sigma^2 / N,   var(theta) = sigma^2 / sum(t_i^2),   cov(theta, rho) = 0.
struct LineFit {
  Line2 line;
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  double sigma = 0;         // residual std of the inliers, floored at the options' sigma_floor
  double rms_residual = 0;  // raw RMS distance of the inliers, same units as the points
  double extent = 0;        // length of the inliers' span along the line
  int num_inliers = 0;
  std::vector<uint8_t> inliers;  // one flag per input point
  // The IRLS scale ran away and was held (LineFitOptions::max_scale_growth): the points hold a
  // second structure beside this line, which the fit left out.
  bool scale_held = false;
  double var_theta = 0;
  double var_rho = 0;

  // The line rotated by d_theta about the centroid and shifted by d_rho along its normal.
  Line2 Perturbed(double d_theta, double d_rho) const;
};

struct LineFitOptions {
  // RANSAC start: iterations and the inlier threshold (in the points' units). Deterministic:
  // the random draws use `seed`.
  int ransac_iterations = 64;
  double ransac_threshold = 1.5;
  uint64_t seed = 7;
  // Tukey-biweight iteratively re-weighted TLS after RANSAC; c = 4.685 sigma with sigma the
  // MAD scale of the residuals, never below `sigma_floor`.
  int irls_iterations = 8;
  double sigma_floor = 0.05;
  // When the IRLS scale ends above this multiple of its start (the RANSAC inliers' MAD), it has
  // run away over a second structure beside the line, and the IRLS is made again with the scale
  // never growing (0: not). The start is truncated at ransac_threshold, so plain Gaussian noise
  // grows it too: by about 1.5x on average at a sigma of ransac_threshold (a NumPy model of this
  // fit), so that such noise is now and then held (2 of 10 seeds in
  // FitLine.GaussianNoiseUpToTheThresholdKeepsItsScale, its scale still within 20 %), noise of
  // 2/3 of it never. A real sleeved shaft's edge past its step grew it about 5.6x (1.2 to 6.7
  // px; docs/results.md, "A sleeve's step"), FitLine.RobustFitDoesNotFollowATaperPastAStep's
  // tapered step 1.9x and more.
  double max_scale_growth = 1.6;
  int min_points = 5;
  void Check() const;  // throws InputError naming the field
};

// Weighted TLS: the line through the weighted centroid along the principal eigenvector of
// the weighted scatter matrix. Fails with kInsufficientData for fewer than 2 points of
// positive weight or points that all coincide.
Expected<LineFit> FitLineTls(const std::vector<Eigen::Vector2d>& points,
                             const std::vector<double>& weights = {});

// Robust fit: RANSAC on pairs of points for a start, then Tukey-IRLS TLS (its scale held when
// it runs away, LineFitOptions::max_scale_growth). Inliers are the points within 3 sigma of the
// final line. Fails with kInsufficientData when fewer than
// options.min_points points (or inliers) are given.
Expected<LineFit> FitLineRobust(const std::vector<Eigen::Vector2d>& points,
                                const LineFitOptions& options = {});

}  // namespace endoscale
