#include "endoscale/pose/instrument_pose.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "endoscale/core/errors.h"
#include "endoscale/core/statistics.h"

namespace endoscale {

std::string_view ToString(TipSource source) {
  switch (source) {
    case TipSource::kRim:
      return "rim";
    case TipSource::kEdgeEnd:
      return "edge_end";
    case TipSource::kFinishChange:
      return "finish_change";
    case TipSource::kNone:
      return "none";
  }
  return "none";
}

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

void PoseUncertaintyOptions::Check() const {
  if (!(edge_correlation_px > 0) || !(min_edge_sigma_px >= 0) || !(tip_sigma_rim_px >= 0) ||
      !(tip_sigma_finish_change_px >= 0) || !(tip_sigma_edge_end_px >= 0)) {
    throw InputError("PoseUncertaintyOptions",
                     "edge_correlation_px must be > 0, the sigmas >= 0 (pixels)");
  }
}

namespace {

// The edge fit with its variances counted over correlated residuals (PoseUncertaintyOptions).
LineFit WithCorrelatedResiduals(LineFit fit, const PoseUncertaintyOptions& o) {
  const double n = std::max(1, fit.num_inliers);
  const double n_eff = std::min(n, std::max(2.0, fit.extent / o.edge_correlation_px));
  const double sigma = std::max(fit.sigma, 1e-9);
  const double inflate = std::pow(std::max(fit.sigma, o.min_edge_sigma_px) / sigma, 2) * n / n_eff;
  fit.var_rho *= inflate;
  fit.var_theta *= inflate;
  return fit;
}

double TipSigmaPx(TipSource source, const PoseUncertaintyOptions& o) {
  switch (source) {
    case TipSource::kRim:
      return o.tip_sigma_rim_px;
    case TipSource::kFinishChange:
      return o.tip_sigma_finish_change_px;
    case TipSource::kEdgeEnd:
      return o.tip_sigma_edge_end_px;
    case TipSource::kNone:
      return 0;
  }
  return 0;
}

// `u` with the tip's position along the axis uncertain by sigma_px pixels of the projected
// axis at axial coordinate s: sigma_s = sigma_px / |d pixel / d s|, added as sigma_s^2 a a^T to
// the point covariance; the per-axis stds follow.
void AddTipAlongAxis(AxisUncertainty& u, const CylinderAxis& axis, const Camera& camera, double s,
                     double sigma_px) {
  if (!(sigma_px > 0)) return;
  const Eigen::Vector3d p0 = axis.point + (s - 0.5) * axis.direction;
  const Eigen::Vector3d p1 = axis.point + (s + 0.5) * axis.direction;
  if (p0.z() <= 0 || p1.z() <= 0) return;
  const double px_per_mm = (camera.ProjectToPixel(p1) - camera.ProjectToPixel(p0)).norm();
  // An axis seen end-on moves its tip little per mm: its along-axis position is poorly known.
  const double sigma_s = sigma_px / std::max(px_per_mm, 1e-3);
  u.covariance.bottomRightCorner<3, 3>() +=
      sigma_s * sigma_s * axis.direction * axis.direction.transpose();
  u.point_std_mm = u.covariance.bottomRightCorner<3, 3>().diagonal().cwiseSqrt();
}

}  // namespace

void InstrumentPoseOptions::Check() const {
  if (!(radius_mm > 0) || !std::isfinite(radius_mm)) {
    throw InputError("--radius-mm",
                     "must be a positive number of millimetres, got " + std::to_string(radius_mm));
  }
  if (min_shaft_area_px < 1)
    throw InputError("InstrumentPoseOptions", "min_shaft_area_px must be >= 1");
  if (max_instruments < 1)
    throw InputError("InstrumentPoseOptions", "max_instruments must be >= 1");
  if (!(max_edge_gap_px > 0)) {
    throw InputError("InstrumentPoseOptions", "max_edge_gap_px must be > 0");
  }
  if (!(max_direction_std_deg > 0)) {
    throw InputError("InstrumentPoseOptions", "max_direction_std_deg must be > 0");
  }
  if (!(min_silhouette_fill >= 0 && min_silhouette_fill <= 1)) {
    throw InputError("InstrumentPoseOptions", "min_silhouette_fill must be in [0, 1]");
  }
  finish.Check();
  uncertainty.Check();
  edges.Check();
  if (!(binary_refit_margin_mm >= 0)) {
    throw InputError("InstrumentPoseOptions", "binary_refit_margin_mm must be >= 0");
  }
  refine.Check();
  edge_choice.Check();
  field_stop.Check();
  axis.Check();
}

namespace {

// The axial coordinate a ray sees: where it meets the cylinder, the surface point's; where it
// passes just outside (a silhouette pixel, or the axis a little off), that of the axis point
// nearest to it; nullopt when neither exists.
std::optional<double> AxialCoordinateSeen(const CylinderAxis& axis, const Eigen::Vector2d& xy) {
  if (const auto depth = CylinderSurfaceDepth(axis, xy)) {
    return axis.AxialCoordinate(*depth * Eigen::Vector3d(xy.x(), xy.y(), 1));
  }
  if (const auto closest = ClosestAxisPointToRay(axis, xy)) return axis.AxialCoordinate(*closest);
  return std::nullopt;
}

// Axial coordinate of the shaft surface point seen along each rim ray (the rim of the shaft's
// end lies on the cylinder's near side, so the first intersection is the rim point).
std::vector<double> RimAxialCoordinates(const CylinderAxis& axis, const Camera& camera,
                                        const std::vector<Eigen::Vector2d>& rim_px) {
  std::vector<double> s;
  for (const auto& xy : camera.PixelsToNormalized(rim_px)) {
    if (const auto a = AxialCoordinateSeen(axis, xy)) s.push_back(*a);
  }
  return s;
}

// Where the straight part of a binary mask's silhouette ends, as an axial coordinate. On each
// side the inlier edge points are walked from the proximal end (largest axial coordinate)
// towards the tip, and the run stops at the first gap of more than `max_gap_px` along the
// edge: past it the silhouette (the clevis' bosses, jaws held in line) only touches the line
// now and then. The farther of the two sides' ends is the tip, so that one side cut short (a
// dent in the mask, another tool over the edge) does not pull it back.
// `mask_fits` are the fits of the mask's edge points (their inlier flags index
// edges.points_ideal), which image refinement replaces in edges.fits.
std::optional<double> StraightEdgeEnd(const CylinderAxis& axis, const Camera& camera,
                                      const ShaftEdges& edges,
                                      const std::array<LineFit, 2>& mask_fits, double max_gap_px) {
  std::optional<double> tip_s;
  for (int side = 0; side < 2; ++side) {
    const auto& pts = edges.points_ideal[side];
    ENDOSCALE_CHECK(mask_fits[side].inliers.size() == pts.size(), "one flag per edge point");
    const Eigen::Vector2d along = mask_fits[side].line.Direction();
    struct Sample {
      double s, t;  // axial coordinate (mm), position along the edge (ideal pixels)
    };
    std::vector<Sample> samples;
    for (size_t i = 0; i < pts.size(); ++i) {
      if (!mask_fits[side].inliers[i]) continue;
      if (auto closest = ClosestAxisPointToRay(axis, camera.IdealToNormalized(pts[i]))) {
        samples.push_back({axis.AxialCoordinate(*closest), along.dot(pts[i])});
      }
    }
    if (samples.size() < 10) continue;
    std::sort(samples.begin(), samples.end(),
              [](const Sample& a, const Sample& b) { return a.s > b.s; });
    // Along the edge the proximal end's t may be the larger or the smaller: follow the run in
    // whichever sense it goes.
    const double sense = samples.back().t >= samples.front().t ? 1.0 : -1.0;
    double reach_t = samples.front().t;
    size_t end = 0;
    for (size_t i = 1; i < samples.size(); ++i) {
      if (sense * (samples[i].t - reach_t) > max_gap_px) break;
      if (sense * (samples[i].t - reach_t) > 0) reach_t = samples[i].t;
      end = i;
    }
    if (end + 1 < 10) continue;  // too short a run to place a tip on
    if (!tip_s || samples[end].s < *tip_s) tip_s = samples[end].s;
  }
  return tip_s;
}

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

// FinishChangeOptions: the axial coordinate of the shaft's end, proximal of the straight
// edges' end `s_edge`, or nullopt when the image shows no change of finish there.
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

// Orients the axis direction away from the distal end: the image of a step along `direction`
// from the shaft centroid's axis point must point against the distal direction.
CylinderAxis OrientAwayFromTip(const CylinderAxis& axis, const Camera& camera,
                               const ShaftEdges& edges) {
  const Eigen::Vector2d centroid_xy = camera.PixelToNormalized(edges.centroid_px);
  const auto base = ClosestAxisPointToRay(axis, centroid_xy);
  const Eigen::Vector3d p = base ? *base : axis.point;
  // A step that stays in front of the camera; its direction in the image is what counts.
  const double step = std::max(0.5, 0.01 * p.z());
  const Eigen::Vector3d q = p + step * axis.direction;
  if (q.z() <= 0 || p.z() <= 0) return axis.direction.z() > 0 ? axis.Flipped() : axis;
  const Eigen::Vector2d image_dir = camera.ProjectToPixel(q) - camera.ProjectToPixel(p);
  return image_dir.dot(edges.distal_direction_px) > 0 ? axis.Flipped() : axis;
}

// A binary mask's edges were fitted over its whole straight silhouette, the clevis and the wrist
// included where they line up with the shaft. Once the tip is placed, the edges are fitted
// again on the points behind it alone (each keeping the source its evidence chose) and the
// axis solved again; `s_tip` is carried over to the new axis through its pixel. Nothing changes
// when a side has too few points left or the new axis cannot be solved.
void RefitBehindTip(const Camera& camera, const cv::Mat& gray, const InstrumentPoseOptions& options,
                    ShaftEdges& edges, const std::array<LineFit, 2>& mask_fits,
                    InstrumentPose& pose, double& s_tip) {
  std::array<LineFit, 2> fits;
  for (int side = 0; side < 2; ++side) {
    std::vector<Eigen::Vector2d> behind;
    for (const Eigen::Vector2d& p : edges.points_ideal[side]) {
      const auto closest = ClosestAxisPointToRay(pose.axis, camera.IdealToNormalized(p));
      if (closest && pose.axis.AxialCoordinate(*closest) > s_tip + options.binary_refit_margin_mm) {
        behind.push_back(p);
      }
    }
    auto fit = FitLineRobust(behind, options.edges.line_fit);
    if (!fit || fit->extent < options.edges.min_edge_length_px) return;
    // The shaft on the positive side, as for the first fit.
    fit->line = fit->line.OrientedTowards(fit->centroid + 2 * mask_fits[side].line.Normal());
    fits[side] = std::move(*fit);
    if (pose.edge_evidence[side].source == EdgeSource::kImage) {
      auto refined = RefineEdgeOnImage(gray, camera, fits[side], options.refine);
      if (!refined) return;
      fits[side] = std::move(*refined);
    }
  }
  const Eigen::Matrix3d K = camera.K();
  auto axis =
      AxisFromEdgeNormals(IdealLineToNormal(fits[0].line, K), IdealLineToNormal(fits[1].line, K),
                          options.radius_mm, options.axis);
  if (!axis) return;
  const CylinderAxis oriented = OrientAwayFromTip(*axis, camera, edges);
  // An axial coordinate of the old axis on the new one: through the point's pixel ray.
  const auto carried = [&](double s) -> std::optional<double> {
    const Eigen::Vector3d p = pose.axis.point + s * pose.axis.direction;
    if (p.z() <= 0) return std::nullopt;
    const auto on_new = ClosestAxisPointToRay(oriented, (p / p.z()).head<2>());
    if (!on_new) return std::nullopt;
    return oriented.AxialCoordinate(*on_new);
  };
  const std::optional<double> tip_on_new = carried(s_tip);
  if (!tip_on_new) return;
  const double shift = *tip_on_new - s_tip;
  if (pose.cylinder_end_axial_mm) {
    pose.cylinder_end_axial_mm =
        carried(*pose.cylinder_end_axial_mm).value_or(*pose.cylinder_end_axial_mm + shift);
  }
  s_tip += shift;
  pose.axis = oriented;
  edges.fits = fits;
  for (int s = 0; s < 2; ++s) {
    pose.edges_ideal_px[s] = fits[s].line.coeffs;
    pose.edge_rms_px[s] = fits[s].rms_residual;
    pose.edge_inliers[s] = fits[s].num_inliers;
  }
}

}  // namespace

const char* ToString(EdgeSource source) { return source == EdgeSource::kImage ? "image" : "mask"; }

void EdgeChoiceOptions::Check() const {
  if (!(min_image_coverage >= 0 && min_image_coverage <= 1)) {
    throw InputError("EdgeChoiceOptions", "min_image_coverage must be in [0, 1]");
  }
  if (!(min_disagreement_px >= 0)) {
    throw InputError("EdgeChoiceOptions", "min_disagreement_px must be >= 0");
  }
}

EdgeEvidence ChooseEdgeSource(const LineFit& mask, const LineFit* refined, double sample_step_px,
                              const EdgeChoiceOptions& options) {
  ENDOSCALE_CHECK(sample_step_px > 0, "a positive sample step");
  EdgeEvidence e;
  if (refined == nullptr) return e;
  e.image_refined = true;
  e.image_rms_px = refined->rms_residual;
  const double samples = std::floor(mask.extent / sample_step_px) + 1;
  e.image_coverage = std::min(1.0, refined->num_inliers / samples);
  const Eigen::Vector2d half = 0.5 * mask.extent * mask.line.Direction();
  e.disagreement_px = std::max(std::abs(refined->line.SignedDistance(mask.centroid + half)),
                               std::abs(refined->line.SignedDistance(mask.centroid - half)));
  const bool image_better = e.image_coverage >= options.min_image_coverage &&
                            e.disagreement_px > options.min_disagreement_px &&
                            refined->rms_residual < mask.rms_residual;
  e.source = image_better ? EdgeSource::kImage : EdgeSource::kMask;
  return e;
}

InstrumentPose EstimateInstrumentPose(const InstrumentMask& instrument, const Camera& camera,
                                      const cv::Mat& gray, const InstrumentPoseOptions& options) {
  InstrumentPose pose;
  auto fail = [&](const Failure& f) {
    pose.status = f.status;
    pose.reason = f.reason;
    return pose;
  };
  auto edges = ExtractShaftEdges(instrument, camera, options.edges);
  if (!edges) return fail(edges.error());

  const std::array<LineFit, 2> mask_fits = edges->fits;
  if (!gray.empty()) {
    for (int s = 0; s < 2; ++s) {
      const auto refined = RefineEdgeOnImage(gray, camera, mask_fits[s], options.refine);
      pose.edge_evidence[s] = ChooseEdgeSource(mask_fits[s], refined ? &*refined : nullptr,
                                               options.refine.sample_step_px, options.edge_choice);
      if (pose.edge_evidence[s].source == EdgeSource::kImage) {
        edges->fits[s] = *refined;
        pose.refined_on_image = true;
      }
    }
  }

  const Eigen::Matrix3d K = camera.K();
  auto axis = AxisFromEdgeNormals(IdealLineToNormal(edges->fits[0].line, K),
                                  IdealLineToNormal(edges->fits[1].line, K), options.radius_mm,
                                  options.axis);
  if (!axis) return fail(axis.error());
  pose.axis = OrientAwayFromTip(*axis, camera, *edges);
  for (int s = 0; s < 2; ++s) {
    pose.edges_ideal_px[s] = edges->fits[s].line.coeffs;
    pose.edge_rms_px[s] = edges->fits[s].rms_residual;
    pose.edge_inliers[s] = edges->fits[s].num_inliers;
  }

  // The tip: the rim where the shaft meets its wrist (label masks), else the end of the
  // straight edges (binary masks), unless the distal end leaves the image.
  std::optional<double> s_tip;
  if (instrument.kind == MaskKind::kPartLabels && edges->rim_points_px.size() >= 3) {
    const auto s = RimAxialCoordinates(pose.axis, camera, edges->rim_points_px);
    if (s.size() >= 3) {
      s_tip = Median(s);
      pose.tip_source = TipSource::kRim;
    }
  }
  if (!s_tip && !edges->distal_end_at_border) {
    s_tip = StraightEdgeEnd(pose.axis, camera, *edges, mask_fits, options.max_edge_gap_px);
    if (s_tip) pose.tip_source = TipSource::kEdgeEnd;
    pose.cylinder_end_axial_mm = s_tip;
    // The straight part may be the shaft and the clevis' collar: the image can tell them apart.
    if (s_tip && !gray.empty() && options.finish.enabled) {
      const auto s_finish = FinishChange(pose.axis, camera, gray, *s_tip, options.finish);
      if (s_finish) {
        s_tip = s_finish;
        pose.tip_source = TipSource::kFinishChange;
      }
    }
  }
  if (s_tip && instrument.kind == MaskKind::kBinary && options.binary_refit_margin_mm > 0) {
    RefitBehindTip(camera, gray, options, *edges, mask_fits, pose, *s_tip);
  }
  if (s_tip) {
    const Eigen::Vector3d tip = pose.axis.point + *s_tip * pose.axis.direction;
    if (tip.z() > 0) {
      pose.tip_cam = tip;
      pose.tip_px = camera.ProjectToPixel(tip);
      if (!pose.cylinder_end_axial_mm) pose.cylinder_end_axial_mm = s_tip;
    } else {
      pose.tip_source = TipSource::kNone;
      pose.cylinder_end_axial_mm.reset();
    }
  }

  const double s_ref = s_tip.value_or(0.0);
  auto scatter = PropagateEdgeUncertainty(edges->fits[0], edges->fits[1], K, pose.axis, s_ref);
  if (!scatter) return fail(scatter.error());
  // What is reported: with the mask's correlated boundary errors and the tip's along the axis.
  auto reported = PropagateEdgeUncertainty(
      WithCorrelatedResiduals(edges->fits[0], options.uncertainty),
      WithCorrelatedResiduals(edges->fits[1], options.uncertainty), K, pose.axis, s_ref);
  pose.uncertainty = reported ? *reported : *scatter;
  if (s_tip) {
    AddTipAlongAxis(pose.uncertainty, pose.axis, camera, s_ref,
                    TipSigmaPx(pose.tip_source, options.uncertainty));
  }
  pose.axis_solved = true;
  if (scatter->direction_std_deg > options.max_direction_std_deg) {
    pose.status = Status::kDegenerate;
    pose.reason = "axis direction uncertain to " + std::to_string(scatter->direction_std_deg) +
                  " deg (limit " + std::to_string(options.max_direction_std_deg) +
                  "): edges too short, too close or too noisy";
  }
  return pose;
}

PoseEstimate EstimateInstrumentPoses(const cv::Mat& mask, const Camera& camera,
                                     const cv::Mat& image, const InstrumentPoseOptions& options) {
  options.Check();
  const cv::Size expected(camera.width(), camera.height());
  if (mask.size() != expected) {
    throw InputError("mask", "size " + std::to_string(mask.cols) + "x" + std::to_string(mask.rows) +
                                 " differs from the calibration's image size " +
                                 std::to_string(expected.width) + "x" +
                                 std::to_string(expected.height));
  }
  cv::Mat gray;
  if (!image.empty()) {
    if (image.size() != expected) {
      throw InputError("image",
                       "size " + std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                           " differs from the calibration's image size " +
                           std::to_string(expected.width) + "x" + std::to_string(expected.height));
    }
    cv::Mat gray8;
    if (image.channels() == 3) {
      cv::cvtColor(image, gray8, cv::COLOR_BGR2GRAY);
    } else if (image.channels() == 4) {
      cv::cvtColor(image, gray8, cv::COLOR_BGRA2GRAY);
    } else {
      gray8 = image;
    }
    gray8.convertTo(gray, CV_32F);
  }

  const LabelMask labels = InterpretMask(mask, "mask");
  const auto instruments = SplitInstruments(labels, options.min_shaft_area_px,
                                            options.max_instruments, options.binary_split);
  PoseEstimate estimate;
  if (instruments.empty()) {
    estimate.status = Status::kNoTool;
    estimate.reason = "no instrument shaft of at least " +
                      std::to_string(options.min_shaft_area_px) + " pixels in the mask";
    return estimate;
  }
  const cv::Mat tool_mask = labels.labels > 0;
  // What the lens sees: the whole image, or the inside of its field stop.
  const cv::Mat seen =
      image.channels() == 3 ? DetectFieldStop(image, options.field_stop).inside : cv::Mat();
  for (size_t i = 0; i < instruments.size(); ++i) {
    InstrumentPose pose = EstimateInstrumentPose(instruments[i], camera, gray, options);
    pose.id = static_cast<int>(i);
    if (pose.axis_solved) {
      pose.silhouette_fill = SilhouetteFill(pose, camera, tool_mask, 3, seen);
    }
    if (pose.status == Status::kOk && pose.silhouette_fill &&
        *pose.silhouette_fill < options.min_silhouette_fill) {
      pose.status = Status::kDegenerate;
      pose.reason =
          "the solved cylinder's image lies only " +
          std::to_string(static_cast<int>(std::lround(100 * *pose.silhouette_fill))) +
          " % on the mask's tool pixels (limit " +
          std::to_string(static_cast<int>(std::lround(100 * options.min_silhouette_fill))) +
          " %): its edges belong to different objects";
    }
    estimate.instruments.push_back(std::move(pose));
  }
  estimate.masks = instruments;
  const auto ok = std::find_if(estimate.instruments.begin(), estimate.instruments.end(),
                               [](const InstrumentPose& p) { return p.status == Status::kOk; });
  if (ok != estimate.instruments.end()) {
    estimate.status = Status::kOk;
  } else {
    estimate.status = Status::kDegenerate;
    estimate.reason = estimate.instruments.front().reason;
  }
  return estimate;
}

std::optional<double> SilhouetteFill(const InstrumentPose& pose, const Camera& camera,
                                     const cv::Mat& tool_mask, int stride_px, const cv::Mat& seen) {
  ENDOSCALE_CHECK(tool_mask.type() == CV_8U && tool_mask.cols == camera.width() &&
                      tool_mask.rows == camera.height(),
                  "SilhouetteFill: a CV_8U mask of the camera's size");
  ENDOSCALE_CHECK(seen.empty() || (seen.type() == CV_8U && seen.size() == tool_mask.size()),
                  "SilhouetteFill: a CV_8U seen mask of the camera's size");
  const bool has_tip = pose.tip_cam.has_value();
  const double s_tip = has_tip ? pose.axis.AxialCoordinate(*pose.tip_cam) : 0.0;
  // The grid's rays are the camera's, undistorted once for every frame and instrument.
  const std::vector<Eigen::Vector2d>& rays = camera.NormalizedGrid(stride_px);
  const int columns = (tool_mask.cols - stride_px / 2 + stride_px - 1) / stride_px;
  const int rows = (tool_mask.rows - stride_px / 2 + stride_px - 1) / stride_px;
  ENDOSCALE_CHECK(rays.size() == static_cast<size_t>(columns) * rows, "the camera's grid layout");
  int inside = 0, on_tool = 0;
  for (size_t k = 0; k < rays.size(); ++k) {
    const auto depth = CylinderSurfaceDepth(pose.axis, rays[k]);
    if (!depth || !(*depth > 0)) continue;
    const Eigen::Vector3d p = *depth * Eigen::Vector3d(rays[k].x(), rays[k].y(), 1);
    if (has_tip && pose.axis.AxialCoordinate(p) < s_tip) continue;
    const int u = stride_px / 2 + static_cast<int>(k % columns) * stride_px;
    const int v = stride_px / 2 + static_cast<int>(k / columns) * stride_px;
    if (!seen.empty() && !seen.at<uint8_t>(v, u)) continue;
    ++inside;
    if (tool_mask.at<uint8_t>(v, u)) ++on_tool;
  }
  if (inside == 0) return std::nullopt;
  return static_cast<double>(on_tool) / inside;
}

cv::Mat ShaftPixels(const PoseEstimate& estimate, const Camera& camera) {
  cv::Mat shaft(camera.height(), camera.width(), CV_8U, cv::Scalar(0));
  ENDOSCALE_CHECK(estimate.masks.size() == estimate.instruments.size(), "one mask per instrument");
  for (size_t i = 0; i < estimate.instruments.size(); ++i) {
    const InstrumentPose& pose = estimate.instruments[i];
    const InstrumentMask& mask = estimate.masks[i];
    if (pose.status != Status::kOk) continue;
    cv::Mat out = shaft(mask.roi);
    if (mask.kind == MaskKind::kPartLabels) {
      out.setTo(255, mask.shaft);
      continue;
    }
    const bool has_tip = pose.tip_cam.has_value();
    const double s_tip = has_tip ? pose.axis.AxialCoordinate(*pose.tip_cam) : 0.0;
    for (int v = 0; v < mask.tool.rows; ++v) {
      const uint8_t* t = mask.tool.ptr<uint8_t>(v);
      uint8_t* o = out.ptr<uint8_t>(v);
      for (int u = 0; u < mask.tool.cols; ++u) {
        if (!t[u]) continue;
        const Eigen::Vector2d xy =
            camera.PixelToNormalized(Eigen::Vector2d(u + mask.roi.x, v + mask.roi.y));
        // The mask bounds the shaft sideways.
        const auto s = AxialCoordinateSeen(pose.axis, xy);
        if (!s) continue;
        if (!has_tip || *s >= s_tip) o[u] = 255;
      }
    }
  }
  return shaft;
}

}  // namespace endoscale
