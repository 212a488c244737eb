#include "endoscale/pipeline/instrument_pose.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "endoscale/core/errors.h"
#include "endoscale/core/statistics.h"

namespace endoscale {

std::string_view ToString(TipSource source) {
  switch (source) {
    case TipSource::kRim:
      return "rim";
    case TipSource::kEdgeEnd:
      return "edge_end";
    case TipSource::kNone:
      return "none";
  }
  return "none";
}

void InstrumentPoseOptions::Check() const {
  if (!(radius_mm > 0) || !std::isfinite(radius_mm)) {
    throw InputError("--radius-mm",
                     "must be a positive number of millimetres, got " + std::to_string(radius_mm));
  }
  if (min_shaft_area_px < 1)
    throw InputError("InstrumentPoseOptions", "min_shaft_area_px must be >= 1");
  if (max_instruments < 1)
    throw InputError("InstrumentPoseOptions", "max_instruments must be >= 1");
  if (!(max_direction_std_deg > 0)) {
    throw InputError("InstrumentPoseOptions", "max_direction_std_deg must be > 0");
  }
  edges.Check();
  refine.Check();
  axis.Check();
}

namespace {

// Axial coordinate of the shaft surface point seen along each rim ray (the rim of the shaft's
// end lies on the cylinder's near side, so the first intersection is the rim point).
std::vector<double> RimAxialCoordinates(const CylinderAxis& axis, const Camera& camera,
                                        const std::vector<Eigen::Vector2d>& rim_px) {
  std::vector<double> s;
  for (const auto& xy : camera.PixelsToNormalized(rim_px)) {
    const auto depth = CylinderSurfaceDepth(axis, xy);
    if (depth) {
      s.push_back(axis.AxialCoordinate(*depth * Eigen::Vector3d(xy.x(), xy.y(), 1)));
    } else if (auto closest = ClosestAxisPointToRay(axis, xy)) {
      s.push_back(axis.AxialCoordinate(*closest));  // just outside the silhouette
    }
  }
  return s;
}

// Axial coordinate of each inlier edge point's tangent point: for a ray tangent to the
// cylinder the closest axis point is the foot of the tangent point.
// `mask_fits` are the fits of the mask's edge points (their inlier flags index
// edges.points_ideal), which image refinement replaces in edges.fits.
std::vector<double> EdgeAxialCoordinates(const CylinderAxis& axis, const Camera& camera,
                                         const ShaftEdges& edges,
                                         const std::array<LineFit, 2>& mask_fits) {
  std::vector<double> s;
  for (int side = 0; side < 2; ++side) {
    const auto& pts = edges.points_ideal[side];
    ENDOSCALE_CHECK(mask_fits[side].inliers.size() == pts.size(), "one flag per edge point");
    for (size_t i = 0; i < pts.size(); ++i) {
      if (!mask_fits[side].inliers[i]) continue;
      if (auto closest = ClosestAxisPointToRay(axis, camera.IdealToNormalized(pts[i]))) {
        s.push_back(axis.AxialCoordinate(*closest));
      }
    }
  }
  return s;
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

}  // namespace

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
    bool all_refined = true;
    std::array<LineFit, 2> refined;
    for (int s = 0; s < 2 && all_refined; ++s) {
      auto r = RefineEdgeOnImage(gray, camera, edges->fits[s], options.refine);
      if (r) {
        refined[s] = std::move(*r);
      } else {
        all_refined = false;
      }
    }
    if (all_refined) {
      edges->fits = refined;
      pose.refined_on_image = true;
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
    auto s = EdgeAxialCoordinates(pose.axis, camera, *edges, mask_fits);
    if (s.size() >= 10) {
      // A low quantile, not the minimum: one stray inlier must not move the tip.
      std::nth_element(s.begin(), s.begin() + s.size() / 100, s.end());
      s_tip = s[s.size() / 100];
      pose.tip_source = TipSource::kEdgeEnd;
    }
  }
  if (s_tip) {
    const Eigen::Vector3d tip = pose.axis.point + *s_tip * pose.axis.direction;
    if (tip.z() > 0) {
      pose.tip_cam = tip;
      pose.tip_px = camera.ProjectToPixel(tip);
    } else {
      pose.tip_source = TipSource::kNone;
    }
  }

  const double s_ref = s_tip.value_or(0.0);
  auto uncertainty = PropagateEdgeUncertainty(edges->fits[0], edges->fits[1], K, pose.axis, s_ref);
  if (!uncertainty) return fail(uncertainty.error());
  pose.uncertainty = *uncertainty;
  pose.axis_solved = true;
  if (pose.uncertainty.direction_std_deg > options.max_direction_std_deg) {
    pose.status = Status::kDegenerate;
    pose.reason = "axis direction uncertain to " +
                  std::to_string(pose.uncertainty.direction_std_deg) + " deg (limit " +
                  std::to_string(options.max_direction_std_deg) +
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
  const auto instruments =
      SplitInstruments(labels, options.min_shaft_area_px, options.max_instruments);
  PoseEstimate estimate;
  if (instruments.empty()) {
    estimate.status = Status::kNoTool;
    estimate.reason = "no instrument shaft of at least " +
                      std::to_string(options.min_shaft_area_px) + " pixels in the mask";
    return estimate;
  }
  for (size_t i = 0; i < instruments.size(); ++i) {
    InstrumentPose pose = EstimateInstrumentPose(instruments[i], camera, gray, options);
    pose.id = static_cast<int>(i);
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

}  // namespace endoscale
