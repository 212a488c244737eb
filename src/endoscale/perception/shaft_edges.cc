#include "endoscale/perception/shaft_edges.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "endoscale/core/errors.h"

namespace endoscale {

void ShaftEdgeOptions::Check() const {
  if (border_margin_px < 0) throw InputError("ShaftEdgeOptions", "border_margin_px must be >= 0");
  if (!(junction_margin_px >= 0)) {
    throw InputError("ShaftEdgeOptions", "junction_margin_px must be >= 0");
  }
  if (!(min_edge_length_px > 0)) {
    throw InputError("ShaftEdgeOptions", "min_edge_length_px must be > 0");
  }
  line_fit.Check();
}

namespace {

struct Boundary {
  std::vector<Eigen::Vector2d> edge_candidates_px;
  std::vector<Eigen::Vector2d> rim_px;
  std::vector<Eigen::Vector2d> border_touch_px;  // shaft pixels at the image border
};

Boundary CollectBoundary(const InstrumentMask& inst, const ShaftEdgeOptions& options) {
  const cv::Mat& shaft = inst.shaft;
  const int W = shaft.cols, H = shaft.rows, m = options.border_margin_px;
  // Distance to the nearest wrist / jaw pixel of this instrument.
  cv::Mat distal_parts = inst.tool & ~inst.shaft;
  cv::Mat junction_distance;
  const bool has_distal = cv::countNonZero(distal_parts) > 0;
  if (has_distal) cv::distanceTransform(~distal_parts, junction_distance, cv::DIST_L2, 3);

  Boundary b;
  const int du[4] = {1, -1, 0, 0}, dv[4] = {0, 0, 1, -1};
  for (int v = 0; v < H; ++v) {
    const uint8_t* row = shaft.ptr<uint8_t>(v);
    for (int u = 0; u < W; ++u) {
      if (!row[u]) continue;
      const bool at_border = u < m || v < m || u >= W - m || v >= H - m;
      if (at_border) {
        b.border_touch_px.emplace_back(u, v);
        continue;
      }
      for (int k = 0; k < 4; ++k) {
        const int nu = u + du[k], nv = v + dv[k];
        if (shaft.at<uint8_t>(nv, nu)) continue;
        if (nu < m || nv < m || nu >= W - m || nv >= H - m) continue;
        const Eigen::Vector2d mid(u + 0.5 * du[k], v + 0.5 * dv[k]);
        if (inst.tool.at<uint8_t>(nv, nu)) {
          b.rim_px.push_back(mid);  // the neighbour is this tool's wrist or jaw
          continue;
        }
        if (has_distal && junction_distance.at<float>(v, u) < options.junction_margin_px) continue;
        b.edge_candidates_px.push_back(mid);
      }
    }
  }
  return b;
}

}  // namespace

Expected<ShaftEdges> ExtractShaftEdges(const InstrumentMask& inst, const Camera& camera,
                                       const ShaftEdgeOptions& options) {
  options.Check();
  if (inst.shaft.size() != cv::Size(camera.width(), camera.height())) {
    throw InputError(
        "mask", "size " + std::to_string(inst.shaft.cols) + "x" + std::to_string(inst.shaft.rows) +
                    " differs from the calibration's " + std::to_string(camera.width()) + "x" +
                    std::to_string(camera.height()));
  }
  // Principal axis of the shaft pixels: the boundary points on either side of it belong to
  // either edge.
  const cv::Moments mo = cv::moments(inst.shaft, true);
  if (mo.m00 < 3) return Fail(Status::kNoTool, "no shaft pixels");
  ShaftEdges out;
  out.centroid_px = Eigen::Vector2d(mo.m10 / mo.m00, mo.m01 / mo.m00);
  Eigen::Matrix2d cov;
  cov << mo.mu20, mo.mu11, mo.mu11, mo.mu02;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
  const Eigen::Vector2d principal = eig.eigenvectors().col(1);
  if (eig.eigenvalues()(1) < 4 * eig.eigenvalues()(0)) {
    return Fail(Status::kDegenerate,
                "shaft region is not elongated (tool seen end-on or mostly hidden)");
  }

  const Boundary boundary = CollectBoundary(inst, options);
  out.rim_points_px = boundary.rim_px;

  // Distal direction along the principal axis: towards the wrist / jaws when the mask shows
  // them, else away from the end that leaves the image.
  const Eigen::Vector2d distal_parts_dir = [&]() -> Eigen::Vector2d {
    const cv::Mat distal_parts = inst.tool & ~inst.shaft;
    const cv::Moments md = cv::moments(distal_parts, true);
    if (md.m00 < 1) return Eigen::Vector2d::Zero();
    return Eigen::Vector2d(md.m10 / md.m00, md.m01 / md.m00) - out.centroid_px;
  }();
  if (distal_parts_dir.norm() > 0) {
    out.distal_direction_px = principal.dot(distal_parts_dir) >= 0 ? principal : -principal;
    out.distal_known = true;
  } else if (!boundary.border_touch_px.empty()) {
    Eigen::Vector2d border_mean = Eigen::Vector2d::Zero();
    for (const auto& p : boundary.border_touch_px) border_mean += p;
    border_mean /= static_cast<double>(boundary.border_touch_px.size());
    out.distal_direction_px =
        principal.dot(border_mean - out.centroid_px) <= 0 ? principal : -principal;
    out.distal_known = true;
  } else {
    // Neither: the end nearer the image centre is taken as distal (tools enter from outside).
    const Eigen::Vector2d centre(camera.width() / 2.0, camera.height() / 2.0);
    out.distal_direction_px = principal.dot(centre - out.centroid_px) >= 0 ? principal : -principal;
  }
  // Does the shaft reach the border at its distal end too (tip out of view)?
  for (const auto& p : boundary.border_touch_px) {
    if ((p - out.centroid_px).dot(out.distal_direction_px) > 0) {
      out.distal_end_at_border = true;
      break;
    }
  }

  std::array<std::vector<Eigen::Vector2d>, 2> side_px;
  const Eigen::Vector2d across(-principal.y(), principal.x());
  for (const auto& p : boundary.edge_candidates_px) {
    side_px[across.dot(p - out.centroid_px) > 0 ? 0 : 1].push_back(p);
  }
  const Eigen::Vector2d interior_ideal = camera.PixelsToIdeal({out.centroid_px}).front();
  for (int s = 0; s < 2; ++s) {
    out.points_ideal[s] = camera.PixelsToIdeal(side_px[s]);
    auto fit = FitLineRobust(out.points_ideal[s], options.line_fit);
    if (!fit) {
      return Fail(Status::kDegenerate,
                  "only one shaft edge is visible (other side: " + fit.error().reason + ")");
    }
    if (fit->extent < options.min_edge_length_px) {
      return Fail(Status::kDegenerate, "only one shaft edge is visible (other side spans " +
                                           std::to_string(fit->extent) + " px)");
    }
    fit->line = fit->line.OrientedTowards(interior_ideal);
    out.fits[s] = std::move(*fit);
  }
  return out;
}

}  // namespace endoscale
