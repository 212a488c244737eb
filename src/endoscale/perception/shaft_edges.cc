#include "endoscale/perception/shaft_edges.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <optional>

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
  int distal_parts_area = 0;                     // wrist and jaw pixels
  Eigen::Vector2d distal_parts_centroid_px = Eigen::Vector2d::Zero();
};

Boundary CollectBoundary(const InstrumentMask& inst, const ShaftEdgeOptions& options) {
  const cv::Mat& shaft = inst.shaft;
  const cv::Mat& tool = inst.tool;
  const int W = inst.image_size.width, H = inst.image_size.height, m = options.border_margin_px;
  const int u0 = inst.roi.x, v0 = inst.roi.y;
  const auto in_image_interior = [&](int u, int v) {
    return u >= m && v >= m && u < W - m && v < H - m;
  };
  // Distance to the nearest wrist / jaw pixel of this instrument, computed only in a window
  // around them grown by the junction margin: farther pixels are outside the margin anyway.
  const cv::Mat distal_parts = tool & ~shaft;
  const cv::Rect distal_box = cv::boundingRect(distal_parts);
  const bool has_distal = distal_box.area() > 0;
  const int grow = static_cast<int>(std::ceil(options.junction_margin_px)) + 1;
  const cv::Rect window =
      has_distal ? (distal_box - cv::Point(grow, grow) + cv::Size(2 * grow, 2 * grow)) &
                       cv::Rect(0, 0, tool.cols, tool.rows)
                 : cv::Rect();
  cv::Mat junction_distance;
  if (has_distal) {
    cv::distanceTransform(~distal_parts(window), junction_distance, cv::DIST_L2, cv::DIST_MASK_3);
  }
  const auto near_junction = [&](int u, int v) {
    if (!has_distal || !window.contains(cv::Point(u, v))) return false;
    return junction_distance.at<float>(v - window.y, u - window.x) < options.junction_margin_px;
  };

  Boundary b;
  const int du[4] = {1, -1, 0, 0}, dv[4] = {0, 0, 1, -1};
  for (int v = 0; v < shaft.rows; ++v) {
    const uint8_t* row = shaft.ptr<uint8_t>(v);
    const uint8_t* above = v > 0 ? shaft.ptr<uint8_t>(v - 1) : nullptr;
    const uint8_t* below = v + 1 < shaft.rows ? shaft.ptr<uint8_t>(v + 1) : nullptr;
    for (int u = 0; u < shaft.cols; ++u) {
      if (!row[u]) continue;
      if (!in_image_interior(u + u0, v + v0)) {
        b.border_touch_px.emplace_back(u + u0, v + v0);
        continue;
      }
      // Fast path: most shaft pixels are surrounded by shaft pixels.
      if (above && below && u > 0 && u + 1 < shaft.cols && row[u - 1] && row[u + 1] && above[u] &&
          below[u]) {
        continue;
      }
      for (int k = 0; k < 4; ++k) {
        const int nu = u + du[k], nv = v + dv[k];
        if (!in_image_interior(nu + u0, nv + v0)) continue;
        // The crop is the tool's box grown by a margin and clipped only at the image border,
        // so every neighbour inside the image lies in the crop.
        ENDOSCALE_CHECK(nu >= 0 && nv >= 0 && nu < shaft.cols && nv < shaft.rows,
                        "neighbour outside the instrument's crop");
        if (shaft.at<uint8_t>(nv, nu)) continue;
        const Eigen::Vector2d mid(u + u0 + 0.5 * du[k], v + v0 + 0.5 * dv[k]);
        if (tool.at<uint8_t>(nv, nu)) {
          b.rim_px.push_back(mid);  // the neighbour is this tool's wrist or jaw
          continue;
        }
        if (near_junction(u, v)) continue;
        b.edge_candidates_px.push_back(mid);
      }
    }
  }
  if (has_distal) {
    const cv::Moments md = cv::moments(distal_parts(distal_box), true);
    b.distal_parts_area = static_cast<int>(md.m00);
    b.distal_parts_centroid_px =
        Eigen::Vector2d(md.m10 / md.m00 + distal_box.x + u0, md.m01 / md.m00 + distal_box.y + v0);
  }
  return b;
}

}  // namespace

Expected<ShaftEdges> ExtractShaftEdges(const InstrumentMask& inst, const Camera& camera,
                                       const ShaftEdgeOptions& options) {
  options.Check();
  if (inst.image_size != cv::Size(camera.width(), camera.height())) {
    throw InputError(
        "mask", "size " + std::to_string(inst.image_size.width) + "x" +
                    std::to_string(inst.image_size.height) + " differs from the calibration's " +
                    std::to_string(camera.width()) + "x" + std::to_string(camera.height()));
  }
  // Principal axis of the shaft pixels: the boundary points on either side of it belong to
  // either edge.
  const cv::Moments mo = cv::moments(inst.shaft, true);
  if (mo.m00 < 3) return Fail(Status::kNoTool, "no shaft pixels");
  ShaftEdges out;
  out.centroid_px = Eigen::Vector2d(mo.m10 / mo.m00 + inst.roi.x, mo.m01 / mo.m00 + inst.roi.y);
  // A short visible shaft (a close tool cut by the image border) is no longer than it is
  // wide: then the whole instrument's axis, shaft plus wrist and jaws along it, serves to
  // split the boundary, when that is elongated.
  auto principal_axis = [](const cv::Moments& m) -> std::optional<Eigen::Vector2d> {
    Eigen::Matrix2d cov;
    cov << m.mu20, m.mu11, m.mu11, m.mu02;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
    if (eig.eigenvalues()(1) < 4 * eig.eigenvalues()(0)) return std::nullopt;
    return Eigen::Vector2d(eig.eigenvectors().col(1));
  };
  std::optional<Eigen::Vector2d> axis_px = principal_axis(mo);
  if (!axis_px && inst.kind == MaskKind::kPartLabels)
    axis_px = principal_axis(cv::moments(inst.tool, true));
  if (!axis_px) {
    return Fail(Status::kDegenerate,
                "shaft region is not elongated (tool seen end-on or mostly hidden)");
  }
  const Eigen::Vector2d principal = *axis_px;

  const Boundary boundary = CollectBoundary(inst, options);
  out.rim_points_px = boundary.rim_px;

  // Distal direction along the principal axis: towards the wrist / jaws when the mask shows
  // them, else away from the end that leaves the image.
  const Eigen::Vector2d distal_parts_dir =
      boundary.distal_parts_area > 0
          ? Eigen::Vector2d(boundary.distal_parts_centroid_px - out.centroid_px)
          : Eigen::Vector2d::Zero();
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
