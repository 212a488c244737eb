#include "endoscale/run/frame_outputs.h"

#include <algorithm>
#include <opencv2/imgproc.hpp>

#include "endoscale/core/errors.h"

namespace endoscale {

cv::Mat ColorizeDepth(const cv::Mat& depth_mm) {
  ENDOSCALE_CHECK(depth_mm.type() == CV_32F, "depth must be CV_32F");
  std::vector<float> known;
  for (int v = 0; v < depth_mm.rows; v += 2) {
    for (int u = 0; u < depth_mm.cols; u += 2) {
      const float z = depth_mm.at<float>(v, u);
      if (z > 0) known.push_back(z);
    }
  }
  cv::Mat color(depth_mm.size(), CV_8UC3, cv::Scalar(0, 0, 0));
  if (known.empty()) return color;
  const auto pct = [&](double q) {
    const size_t k = static_cast<size_t>(q * (known.size() - 1));
    std::nth_element(known.begin(), known.begin() + k, known.end());
    return known[k];
  };
  const float lo = pct(0.02), hi = std::max(pct(0.98), lo + 1e-3f);
  cv::Mat scaled;
  // Near is 255 (red in TURBO), far 0 (blue).
  depth_mm.convertTo(scaled, CV_8U, -255.0 / (hi - lo), 255.0 * hi / (hi - lo));
  cv::applyColorMap(scaled, color, cv::COLORMAP_TURBO);
  color.setTo(cv::Scalar(0, 0, 0), depth_mm <= 0);
  return color;
}

namespace {

// Points of an ideal (undistorted) pixel line inside the image, mapped to distorted pixels.
std::vector<cv::Point> LinePolyline(const Eigen::Vector3d& line, const Camera& camera) {
  std::vector<Eigen::Vector2d> ideal;
  const double a = line.x(), b = line.y(), c = line.z();
  const int n = 200;
  for (int i = 0; i <= n; ++i) {
    if (std::abs(b) > std::abs(a)) {  // v as a function of u
      const double u = -0.25 * camera.width() + 1.5 * camera.width() * i / n;
      ideal.emplace_back(u, -(a * u + c) / b);
    } else {
      const double v = -0.25 * camera.height() + 1.5 * camera.height() * i / n;
      ideal.emplace_back(-(b * v + c) / a, v);
    }
  }
  std::vector<Eigen::Vector2d> xy;
  for (const auto& p : ideal) xy.push_back(camera.IdealToNormalized(p));
  std::vector<cv::Point> out;
  for (const auto& p : camera.NormalizedToPixels(xy)) {
    if (p.x() >= -1 && p.y() >= -1 && p.x() <= camera.width() && p.y() <= camera.height()) {
      out.emplace_back(static_cast<int>(std::lround(p.x())), static_cast<int>(std::lround(p.y())));
    }
  }
  return out;
}

}  // namespace

cv::Mat DrawOverlay(const cv::Mat& bgr, const PoseEstimate& poses, const Camera& camera,
                    const std::string& caption) {
  cv::Mat out;
  if (bgr.empty()) {
    out = cv::Mat(camera.height(), camera.width(), CV_8UC3, cv::Scalar(40, 40, 40));
  } else if (bgr.channels() == 1) {
    cv::cvtColor(bgr, out, cv::COLOR_GRAY2BGR);
  } else {
    out = bgr.clone();
  }
  for (const InstrumentPose& p : poses.instruments) {
    if (!p.axis_solved) continue;
    for (const auto& edge : p.edges_ideal_px) {
      const auto line = LinePolyline(edge, camera);
      if (line.size() > 1) cv::polylines(out, line, false, cv::Scalar(0, 220, 0), 1, cv::LINE_AA);
    }
    // The axis from the tip (or the closest point) back along the shaft.
    const Eigen::Vector3d start = p.tip_cam ? *p.tip_cam : p.axis.point;
    std::vector<cv::Point> axis;
    for (int i = 0; i <= 60; ++i) {
      const Eigen::Vector3d q = start + (2.0 * i) * p.axis.direction;
      if (q.z() <= 1) break;
      const Eigen::Vector2d px = camera.ProjectToPixel(q);
      axis.emplace_back(static_cast<int>(std::lround(px.x())),
                        static_cast<int>(std::lround(px.y())));
    }
    if (axis.size() > 1) cv::polylines(out, axis, false, cv::Scalar(0, 220, 255), 1, cv::LINE_AA);
    if (p.tip_px) {
      cv::circle(out, cv::Point(static_cast<int>(p.tip_px->x()), static_cast<int>(p.tip_px->y())),
                 6, cv::Scalar(0, 0, 255), 2, cv::LINE_AA);
    }
  }
  cv::putText(out, caption, cv::Point(8, 22), cv::FONT_HERSHEY_SIMPLEX, 0.55, cv::Scalar(0, 0, 0),
              3, cv::LINE_AA);
  cv::putText(out, caption, cv::Point(8, 22), cv::FONT_HERSHEY_SIMPLEX, 0.55,
              cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  return out;
}

}  // namespace endoscale
