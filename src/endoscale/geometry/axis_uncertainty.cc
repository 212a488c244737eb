#include "endoscale/geometry/axis_uncertainty.h"

#include <algorithm>
#include <cmath>

namespace endoscale {

Eigen::Vector3d IdealLineToNormal(const Line2& line_ideal, const Eigen::Matrix3d& K) {
  return (K.transpose() * line_ideal.coeffs).normalized();
}

namespace {

// (direction, point at s_ref) of the axis from two perturbed lines, direction signed like
// `reference`.
Expected<Eigen::Matrix<double, 6, 1>> Solve(const Line2& l1, const Line2& l2,
                                            const Eigen::Matrix3d& K, const CylinderAxis& reference,
                                            double s_ref) {
  AxisFromEdgesOptions options;
  options.min_angular_width_rad = 0;
  auto axis = AxisFromEdgeNormals(IdealLineToNormal(l1, K), IdealLineToNormal(l2, K),
                                  reference.radius_mm, options);
  if (!axis) return tl::unexpected(axis.error());
  if (axis->direction.dot(reference.direction) < 0) *axis = axis->Flipped();
  // The reference point moves with the solution: the same axial coordinate measured from the
  // perturbed closest point would drift, so take the point closest to the reference one.
  const Eigen::Vector3d p_ref = reference.point + s_ref * reference.direction;
  const Eigen::Vector3d p =
      axis->point + axis->direction.dot(p_ref - axis->point) * axis->direction;
  Eigen::Matrix<double, 6, 1> out;
  out << axis->direction, p;
  return out;
}

}  // namespace

Expected<AxisUncertainty> PropagateEdgeUncertainty(const LineFit& edge1_ideal,
                                                   const LineFit& edge2_ideal,
                                                   const Eigen::Matrix3d& K,
                                                   const CylinderAxis& reference, double s_ref_mm) {
  const LineFit* fits[2] = {&edge1_ideal, &edge2_ideal};
  Eigen::Matrix<double, 6, 4> J;
  Eigen::Vector4d variances;
  for (int line = 0; line < 2; ++line) {
    for (int param = 0; param < 2; ++param) {
      const int col = 2 * line + param;
      const double var = param == 0 ? fits[line]->var_theta : fits[line]->var_rho;
      if (!std::isfinite(var)) return Fail(Status::kDegenerate, "edge line variance is infinite");
      variances(col) = var;
      // A step of a tenth of a standard deviation keeps the difference in the linear range.
      const double h = std::max(0.1 * std::sqrt(var), param == 0 ? 1e-9 : 1e-7);
      Line2 plus[2] = {fits[0]->line, fits[1]->line};
      Line2 minus[2] = {fits[0]->line, fits[1]->line};
      plus[line] = param == 0 ? fits[line]->Perturbed(h, 0) : fits[line]->Perturbed(0, h);
      minus[line] = param == 0 ? fits[line]->Perturbed(-h, 0) : fits[line]->Perturbed(0, -h);
      auto f_plus = Solve(plus[0], plus[1], K, reference, s_ref_mm);
      auto f_minus = Solve(minus[0], minus[1], K, reference, s_ref_mm);
      if (!f_plus || !f_minus) {
        return Fail(Status::kDegenerate, "the axis does not survive a small change of an edge");
      }
      J.col(col) = (*f_plus - *f_minus) / (2 * h);
    }
  }
  AxisUncertainty u;
  u.covariance = J * variances.asDiagonal() * J.transpose();
  const double dir_var = u.covariance.block<3, 3>(0, 0).trace();  // small-angle: |da|^2
  u.direction_std_deg = std::sqrt(std::max(dir_var, 0.0)) * 180 / M_PI;
  for (int i = 0; i < 3; ++i)
    u.point_std_mm(i) = std::sqrt(std::max(u.covariance(3 + i, 3 + i), 0.0));
  const Eigen::Vector3d n1 = IdealLineToNormal(edge1_ideal.line, K);
  const Eigen::Vector3d n2 = IdealLineToNormal(edge2_ideal.line, K);
  u.angular_width_deg = (M_PI - std::acos(std::clamp(n1.dot(n2), -1.0, 1.0))) * 180 / M_PI;
  return u;
}

void AddAxialPositionUncertainty(AxisUncertainty& u, const CylinderAxis& axis, const Camera& camera,
                                 double s_mm, double sigma_px) {
  if (!(sigma_px > 0)) return;
  const Eigen::Vector3d p0 = axis.point + (s_mm - 0.5) * axis.direction;
  const Eigen::Vector3d p1 = axis.point + (s_mm + 0.5) * axis.direction;
  if (p0.z() <= 0 || p1.z() <= 0) return;
  const double px_per_mm = (camera.ProjectToPixel(p1) - camera.ProjectToPixel(p0)).norm();
  AddAxialPositionUncertaintyMm(u, axis, sigma_px / std::max(px_per_mm, 1e-3));
}

void AddAxialPositionUncertaintyMm(AxisUncertainty& u, const CylinderAxis& axis, double sigma_mm) {
  if (!(sigma_mm > 0)) return;
  u.covariance.bottomRightCorner<3, 3>() +=
      sigma_mm * sigma_mm * axis.direction * axis.direction.transpose();
  u.point_std_mm = u.covariance.bottomRightCorner<3, 3>().diagonal().cwiseSqrt();
}

}  // namespace endoscale
