#include "endoscale/run/frame_outputs.h"

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "endoscale/core/errors.h"

namespace endoscale {

std::pair<float, float> DepthColorRange(const cv::Mat& depth_mm) {
  ENDOSCALE_CHECK(depth_mm.type() == CV_32F, "depth must be CV_32F");
  std::vector<float> known;
  for (int v = 0; v < depth_mm.rows; v += 2) {
    for (int u = 0; u < depth_mm.cols; u += 2) {
      const float z = depth_mm.at<float>(v, u);
      if (z > 0) known.push_back(z);
    }
  }
  if (known.empty()) return {0.f, 0.f};
  const auto pct = [&](double q) {
    const size_t k = static_cast<size_t>(q * (known.size() - 1));
    std::nth_element(known.begin(), known.begin() + k, known.end());
    return known[k];
  };
  const float lo = pct(0.02);
  return {lo, std::max(pct(0.98), lo + 1e-3f)};
}

namespace {

cv::Mat ColorizeBetween(const cv::Mat& depth_mm, float lo, float hi) {
  cv::Mat scaled, color;
  // Near is 255 (red in TURBO), far 0 (blue).
  depth_mm.convertTo(scaled, CV_8U, -255.0 / (hi - lo), 255.0 * hi / (hi - lo));
  cv::applyColorMap(scaled, color, cv::COLORMAP_TURBO);
  color.setTo(cv::Scalar(0, 0, 0), depth_mm <= 0);
  return color;
}

// Text height scaled to the image: 0.55 at 640 px, never under 0.35.
double FontScale(int width) { return std::max(0.35, 0.55 * width / 640.0); }

void PutOutlined(cv::Mat& image, const std::string& text, cv::Point at, double scale,
                 const cv::Scalar& colour = cv::Scalar(255, 255, 255)) {
  cv::putText(image, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0), 3,
              cv::LINE_AA);
  cv::putText(image, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, colour, 1, cv::LINE_AA);
}

// `text` broken at spaces into lines that fit `width` pixels at `scale`.
std::vector<std::string> Wrap(const std::string& text, int width, double scale) {
  std::vector<std::string> lines;
  std::string line;
  std::istringstream words(text);
  std::string word;
  while (words >> word) {
    const std::string candidate = line.empty() ? word : line + " " + word;
    int baseline = 0;
    const int w = cv::getTextSize(candidate, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &baseline).width;
    if (w > width && !line.empty()) {
      lines.push_back(line);
      line = word;
    } else {
      line = candidate;
    }
  }
  if (!line.empty()) lines.push_back(line);
  return lines;
}

uint32_t Crc32(const uchar* data, size_t n, uint32_t crc = 0xFFFFFFFFu) {
  for (size_t i = 0; i < n; ++i) {
    crc ^= data[i];
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
  }
  return crc;
}

void PutBigEndian(std::vector<uchar>& out, uint32_t v) {
  for (int shift = 24; shift >= 0; shift -= 8) out.push_back(static_cast<uchar>(v >> shift));
}

}  // namespace

cv::Mat ColorizeDepth(const cv::Mat& depth_mm) {
  const auto [lo, hi] = DepthColorRange(depth_mm);
  if (hi <= 0) return cv::Mat(depth_mm.size(), CV_8UC3, cv::Scalar(0, 0, 0));
  return ColorizeBetween(depth_mm, lo, hi);
}

std::vector<uchar> AddPngTextChunks(
    const std::vector<uchar>& png, const std::vector<std::pair<std::string, std::string>>& chunks) {
  static const uchar kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  ENDOSCALE_CHECK(png.size() > 33 && std::equal(kSignature, kSignature + 8, png.begin()),
                  "PNG bytes expected");
  const size_t after_ihdr = 8 + 4 + 4 + 13 + 4;  // signature, then IHDR: length, type, data, CRC
  std::vector<uchar> out(png.begin(), png.begin() + after_ihdr);
  for (const auto& [keyword, text] : chunks) {
    std::vector<uchar> body = {'t', 'E', 'X', 't'};
    body.insert(body.end(), keyword.begin(), keyword.end());
    body.push_back(0);
    body.insert(body.end(), text.begin(), text.end());
    PutBigEndian(out, static_cast<uint32_t>(body.size() - 4));
    out.insert(out.end(), body.begin(), body.end());
    PutBigEndian(out, Crc32(body.data(), body.size()) ^ 0xFFFFFFFFu);
  }
  out.insert(out.end(), png.begin() + after_ihdr, png.end());
  return out;
}

std::vector<uchar> DepthPngWithLegend(const cv::Mat& depth_mm) {
  const auto [lo, hi] = DepthColorRange(depth_mm);
  const cv::Mat image = hi > 0 ? ColorizeBetween(depth_mm, lo, hi)
                               : cv::Mat(depth_mm.size(), CV_8UC3, cv::Scalar(0, 0, 0));
  const double scale = FontScale(depth_mm.cols);
  const int strip_height = static_cast<int>(std::lround(44 * scale / 0.55));
  cv::Mat strip(strip_height, depth_mm.cols, CV_8UC3, cv::Scalar(30, 30, 30));
  const int margin = depth_mm.cols / 20, bar_height = strip_height / 3;
  char near_text[32], far_text[32];
  if (hi > 0) {
    cv::Mat ramp(1, depth_mm.cols - 2 * margin, CV_8U);
    for (int u = 0; u < ramp.cols; ++u)
      ramp.at<uchar>(0, u) = cv::saturate_cast<uchar>(255 - 255.0 * u / (ramp.cols - 1));
    cv::Mat bar;
    cv::applyColorMap(ramp, bar, cv::COLORMAP_TURBO);
    cv::resize(bar, bar, cv::Size(ramp.cols, bar_height), 0, 0, cv::INTER_NEAREST);
    bar.copyTo(strip(cv::Rect(margin, 4, ramp.cols, bar_height)));
    std::snprintf(near_text, sizeof(near_text), "%.0f mm", lo);
    std::snprintf(far_text, sizeof(far_text), "%.0f mm", hi);
    const int text_y = strip_height - 6;
    PutOutlined(strip, near_text, cv::Point(margin, text_y), scale);
    int baseline = 0;
    const int far_w =
        cv::getTextSize(far_text, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &baseline).width;
    PutOutlined(strip, far_text, cv::Point(depth_mm.cols - margin - far_w, text_y), scale);
    PutOutlined(strip, "depth, black: unknown",
                cv::Point(depth_mm.cols / 2 - static_cast<int>(70 * scale / 0.55), text_y), scale);
  } else {
    PutOutlined(strip, "no depth known", cv::Point(margin, strip_height - 8), scale);
  }
  cv::Mat whole;
  cv::vconcat(image, strip, whole);
  std::vector<uchar> png;
  cv::imencode(".png", whole, png);
  char lo_text[32], hi_text[32];
  std::snprintf(lo_text, sizeof(lo_text), "%.3f", lo);
  std::snprintf(hi_text, sizeof(hi_text), "%.3f", hi);
  return AddPngTextChunks(png, {{"endoscale:near_mm", lo_text},
                                {"endoscale:far_mm", hi_text},
                                {"endoscale:unit", "mm"},
                                {"endoscale:colormap", "TURBO, near red, far blue, black unknown"},
                                {"endoscale:rows_of_depth", std::to_string(depth_mm.rows)}});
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
  const double scale = FontScale(out.cols);
  for (const InstrumentPose& p : poses.instruments) {
    if (!p.axis_solved) continue;
    // By the tip, else by where the axis enters the image.
    const Eigen::Vector3d at_cam = p.tip_cam ? *p.tip_cam : p.axis.point;
    if (at_cam.z() <= 1) continue;
    const Eigen::Vector2d px = p.tip_px ? *p.tip_px : camera.ProjectToPixel(at_cam);
    char label[64];
    if (p.tip_cam) {
      std::snprintf(label, sizeof(label), "#%d %s %.0f mm", p.id,
                    std::string(ToString(p.status)).c_str(), p.tip_cam->z());
    } else {
      std::snprintf(label, sizeof(label), "#%d %s", p.id, std::string(ToString(p.status)).c_str());
    }
    int baseline = 0;
    const cv::Size size = cv::getTextSize(label, cv::FONT_HERSHEY_SIMPLEX, scale, 1, &baseline);
    const int x =
        std::clamp(static_cast<int>(px.x()) + 8, 2, std::max(2, out.cols - size.width - 2));
    const int y = std::clamp(static_cast<int>(px.y()) - 8, size.height + 2, out.rows - 4);
    PutOutlined(out, label, cv::Point(x, y), scale,
                p.status == Status::kOk ? cv::Scalar(255, 255, 255) : cv::Scalar(80, 160, 255));
  }
  const std::vector<std::string> lines = Wrap(caption, out.cols - 16, scale);
  const int line_height = static_cast<int>(std::lround(26 * scale / 0.55));
  for (size_t i = 0; i < lines.size(); ++i) {
    PutOutlined(out, lines[i], cv::Point(8, line_height * static_cast<int>(i + 1) - 4), scale);
  }
  return out;
}

}  // namespace endoscale
