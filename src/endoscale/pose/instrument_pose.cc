#include "endoscale/pose/instrument_pose.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <optional>

#include "endoscale/core/errors.h"
#include "endoscale/core/statistics.h"
#include "endoscale/pose/edge_end_tip.h"
#include "endoscale/pose/rim_tip.h"
#include "endoscale/pose/silhouette_check.h"

namespace endoscale {

void PoseUncertaintyOptions::Check() const {
  if (!(edge_correlation_px > 0) || !(min_edge_sigma_px >= 0) || !(tip_sigma_rim_px >= 0) ||
      !(tip_sigma_finish_change_px >= 0) || !(tip_sigma_edge_end_px >= 0)) {
    throw InputError("PoseUncertaintyOptions",
                     "edge_correlation_px must be > 0, the sigmas >= 0 (pixels)");
  }
  if (!(edge_end_run_on_mm >= 0) || !(finish_change_collar_mm >= 0)) {
    throw InputError("PoseUncertaintyOptions",
                     "edge_end_run_on_mm and finish_change_collar_mm must be >= 0 (mm)");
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

}  // namespace

void InstrumentPoseOptions::Check() const {
  if (!(radius_mm > 0) || !std::isfinite(radius_mm)) {
    throw OptionError("InstrumentPoseOptions.radius_mm",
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
  if (!(binary_refit_margin_mm >= 0) || !(edge_end_refit_margin_mm >= 0)) {
    throw InputError("InstrumentPoseOptions",
                     "binary_refit_margin_mm and edge_end_refit_margin_mm must be >= 0 (mm)");
  }
  refine.Check();
  edge_choice.Check();
  field_stop.Check();
  axis.Check();
}

namespace {

// A binary mask's edges were fitted over its whole straight silhouette, the clevis and the wrist
// included where they line up with the shaft. Once the tip is placed, the edges are fitted
// again on the points behind it alone (each keeping the source its evidence chose) and the
// axis solved again; `s_tip` is carried over to the new axis through its pixel. Nothing changes
// when a side has too few points left or the new axis cannot be solved.
void RefitBehindTip(const Camera& camera, const cv::Mat& gray, const InstrumentPoseOptions& options,
                    double margin_mm, ShaftEdges& edges, const std::array<LineFit, 2>& mask_fits,
                    InstrumentPose& pose, double& s_tip) {
  std::array<LineFit, 2> fits;
  for (int side = 0; side < 2; ++side) {
    std::vector<Eigen::Vector2d> behind;
    for (const Eigen::Vector2d& p : edges.points_ideal[side]) {
      const auto closest = ClosestAxisPointToRay(pose.axis, camera.IdealToNormalized(p));
      if (closest && pose.axis.AxialCoordinate(*closest) > s_tip + margin_mm) {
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
  const CylinderAxis oriented =
      OrientAwayFromTip(*axis, camera, edges.centroid_px, edges.distal_direction_px);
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
  pose.axis = OrientAwayFromTip(*axis, camera, edges->centroid_px, edges->distal_direction_px);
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
      if (!gray.empty() && options.finish.enabled) {
        const auto check = CheckRimFinish(pose.axis, camera, gray, *s_tip, options.finish);
        if (check && check->distal_change_axial_mm) {
          pose.tip_alternative_distal_mm = *s_tip - *check->distal_change_axial_mm;
        }
      }
    }
  }
  if (!s_tip && !edges->distal_end_at_border) {
    s_tip = StraightEdgeEnd(pose.axis, camera, *edges, mask_fits, options.max_edge_gap_px);
    if (s_tip) pose.tip_source = TipSource::kEdgeEnd;
    pose.cylinder_end_axial_mm = s_tip;
    // The straight part may be the shaft and the clevis' collar: the image can tell them apart.
    // Not where the mask's edges step in (a fit that left a second, parallel structure out: a
    // sleeve's end, the narrower part past it): there the straight part ends at a change of
    // radius, not over a collar of the shaft's, and a change of light along the sleeve would be
    // taken for the shaft's end (the real sleeved shaft of docs/results.md, "A sleeve's step").
    const bool edges_step_in = mask_fits[0].scale_held || mask_fits[1].scale_held;
    if (s_tip && !gray.empty() && options.finish.enabled && !edges_step_in) {
      const auto s_finish = FinishChange(pose.axis, camera, gray, *s_tip, options.finish);
      if (s_finish) {
        s_tip = s_finish;
        pose.tip_source = TipSource::kFinishChange;
      }
    }
  }
  if (s_tip && instrument.kind == MaskKind::kBinary && options.binary_refit_margin_mm > 0) {
    const double margin_mm = pose.tip_source == TipSource::kEdgeEnd
                                 ? options.edge_end_refit_margin_mm
                                 : options.binary_refit_margin_mm;
    RefitBehindTip(camera, gray, options, margin_mm, *edges, mask_fits, pose, *s_tip);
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
  pose.uncertainty_axial_mm = s_ref;
  if (s_tip) {
    AddAxialPositionUncertainty(pose.uncertainty, pose.axis, camera, s_ref,
                                TipSigmaPx(pose.tip_source, options.uncertainty));
    if (pose.tip_source == TipSource::kEdgeEnd) {
      AddAxialPositionUncertaintyMm(pose.uncertainty, pose.axis,
                                    options.uncertainty.edge_end_run_on_mm / std::sqrt(3.0));
    }
    if (pose.tip_source == TipSource::kFinishChange) {
      AddAxialPositionUncertaintyMm(pose.uncertainty, pose.axis,
                                    options.uncertainty.finish_change_collar_mm / std::sqrt(3.0));
    }
    // Two places the tip may be, at the rim or d along at the image's change, equally likely:
    // their second moment about the rim is d^2 / 2.
    if (pose.tip_alternative_distal_mm) {
      AddAxialPositionUncertaintyMm(pose.uncertainty, pose.axis,
                                    *pose.tip_alternative_distal_mm / std::sqrt(2.0));
    }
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
                                     const cv::Mat& image, const InstrumentPoseOptions& options,
                                     const cv::Mat& field_stop) {
  options.Check();
  const cv::Size expected(camera.width(), camera.height());
  // The image first: a mask segmented from it has its size.
  const auto size_problem = [&](const cv::Mat& m, const char* what) {
    if (m.size() == expected) return;
    throw InputError(what, "is " + std::to_string(m.cols) + "x" + std::to_string(m.rows) +
                               ", the calibration " + std::to_string(expected.width) + "x" +
                               std::to_string(expected.height) +
                               ": give a calibration for this size, or frames of that size");
  };
  if (!image.empty()) size_problem(image, "image");
  size_problem(mask, "mask");
  if (!field_stop.empty()) {
    size_problem(field_stop, "field stop");
    if (field_stop.type() != CV_8UC1) {
      throw InputError("field stop", "must be CV_8U (255 where the scene is seen)");
    }
  }
  cv::Mat gray;
  if (!image.empty()) {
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
  const cv::Mat seen = !field_stop.empty()     ? field_stop
                       : image.channels() == 3 ? DetectFieldStop(image, options.field_stop).inside
                                               : cv::Mat();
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
