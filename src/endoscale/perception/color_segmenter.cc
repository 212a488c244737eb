#include "endoscale/perception/color_segmenter.h"

#include <algorithm>
#include <cmath>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "endoscale/core/errors.h"
#include "endoscale/perception/components.h"

namespace endoscale {

void ColorSegmenterOptions::Check() const {
  const auto unit = [](double v, const char* name) {
    if (!(v >= 0 && v <= 1))
      throw InputError("ColorSegmenterOptions", std::string(name) + " must be in [0, 1]");
  };
  unit(max_saturation, "max_saturation");
  unit(dark_value, "dark_value");
  unit(border_value, "border_value");
  unit(highlight_value, "highlight_value");
  unit(highlight_saturation, "highlight_saturation");
  if (!(dark_min_red_ratio > 1))
    throw InputError("ColorSegmenterOptions", "dark_min_red_ratio must be > 1");
  if (open_radius_px < 0 || close_radius_px < 0) {
    throw InputError("ColorSegmenterOptions", "morphology radii must be >= 0");
  }
  if (!(min_area_fraction >= 0 && min_area_fraction < 1)) {
    throw InputError("ColorSegmenterOptions", "min_area_fraction must be in [0, 1)");
  }
}

namespace {

cv::Mat Disk(int radius) {
  return cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1));
}

// Background pixels reachable from the image border through dark pixels.
cv::Mat DarkBorder(const cv::Mat& dark) {
  cv::Mat labels;
  const int n = cv::connectedComponents(dark, labels, 8, CV_32S);
  std::vector<uint8_t> touches(n, 0);
  for (int u = 0; u < labels.cols; ++u) {
    touches[labels.at<int>(0, u)] = touches[labels.at<int>(labels.rows - 1, u)] = 1;
  }
  for (int v = 0; v < labels.rows; ++v) {
    touches[labels.at<int>(v, 0)] = touches[labels.at<int>(v, labels.cols - 1)] = 1;
  }
  touches[0] = 0;  // label 0 is "not dark"
  cv::Mat out(dark.size(), CV_8U);
  const int rows = labels.rows, cols = labels.cols;  // locals: byte stores would reload them
  for (int v = 0; v < rows; ++v) {
    const int* l = labels.ptr<int>(v);
    uint8_t* o = out.ptr<uint8_t>(v);
    for (int u = 0; u < cols; ++u) o[u] = touches[l[u]] ? 255 : 0;
  }
  return out;
}

void FillHoles(cv::Mat& mask) {
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(mask.clone(), contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
  cv::drawContours(mask, contours, -1, cv::Scalar(255), cv::FILLED);
}

void RemoveSmallComponents(cv::Mat& mask, int min_area) {
  cv::Mat labels;
  const int n = cv::connectedComponents(mask, labels, 8, CV_32S);
  const std::vector<int> area = ComponentAreas(labels, n);
  const int rows = labels.rows, cols = labels.cols;  // locals: byte stores would reload them
  std::vector<uint8_t> keep(n, 0);
  for (int c = 1; c < n; ++c) keep[c] = area[c] >= min_area;
  for (int v = 0; v < rows; ++v) {
    const int* l = labels.ptr<int>(v);
    uint8_t* m = mask.ptr<uint8_t>(v);
    for (int u = 0; u < cols; ++u) m[u] = keep[l[u]] ? 255 : 0;
  }
}

}  // namespace

cv::Mat SegmentInstrumentsByColor(const cv::Mat& bgr, const ColorSegmenterOptions& options) {
  options.Check();
  if (bgr.empty() || bgr.type() != CV_8UC3) {
    throw InputError("image", "the colour segmenter needs an 8-bit BGR image");
  }
  cv::Mat tool(bgr.size(), CV_8U), dark_mask(bgr.size(), CV_8U);
  // Integer tests, no division: saturation (mx - mn) / mx <= s is (mx - mn) <= s mx, with the
  // thresholds scaled by 256 (value in 0..255).
  const int s_max = static_cast<int>(std::lround(options.max_saturation * 256));
  const int h_sat = static_cast<int>(std::lround(options.highlight_saturation * 256));
  const int h_value = static_cast<int>(std::ceil(options.highlight_value * 255));
  const int dark = static_cast<int>(std::floor(options.dark_value * 255));
  const int border = static_cast<int>(std::floor(options.border_value * 255));
  const int red_ratio = static_cast<int>(std::lround(options.dark_min_red_ratio * 256));
  // Planar channels and branch-free integer tests: a loop the compiler vectorises.
  cv::Mat planes[3];
  cv::split(bgr, planes);
  // Rows in parallel (OpenCV's threads: cv::setNumThreads); within a row, locals for the
  // bounds and __restrict row pointers, without which byte stores (which may alias anything)
  // keep the compiler from knowing the trip count and vectorising.
  const int cols = bgr.cols;
  const int thresholds[6] = {s_max, h_sat, h_value, dark, border, red_ratio};
  cv::parallel_for_(
      cv::Range(0, bgr.rows),
      [&](const cv::Range& range) {
        // Locals, not captures: the byte stores could alias a capture, and the compiler would
        // reload it at every pixel instead of vectorising.
        const int n = cols, s_max_ = thresholds[0], h_sat_ = thresholds[1],
                  h_value_ = thresholds[2], dark_ = thresholds[3], border_ = thresholds[4],
                  red_ratio_ = thresholds[5];
        for (int v = range.start; v < range.end; ++v) {
          const uint8_t* __restrict pb = planes[0].ptr<uint8_t>(v);
          const uint8_t* __restrict pg = planes[1].ptr<uint8_t>(v);
          const uint8_t* __restrict pr = planes[2].ptr<uint8_t>(v);
          uint8_t* __restrict t = tool.ptr<uint8_t>(v);
          uint8_t* __restrict d = dark_mask.ptr<uint8_t>(v);
          for (int u = 0; u < n; ++u) {
            const int b = pb[u], g = pg[u], r = pr[u];
            const int gb = std::max(g, b);
            const int mx = std::max(r, gb), mn = std::min(r, std::min(g, b));
            const int chroma256 = (mx - mn) * 256;
            const bool is_highlight = (mx >= h_value_) & (chroma256 <= h_sat_ * mx);
            const bool red = (r * 256 >= red_ratio_ * gb) & (r > gb);
            const bool grey = chroma256 <= s_max_ * mx;
            const bool dark_not_red = (mx <= dark_) & !red;
            d[u] = static_cast<uint8_t>(-static_cast<int>(mx <= border_));
            t[u] = static_cast<uint8_t>(-static_cast<int>((!is_highlight) & (grey | dark_not_red)));
          }
        }
      },
      4);
  // The dark frame border and vignetted corners are not instruments.
  tool.setTo(0, DarkBorder(dark_mask));

  const double scale = bgr.cols / 640.0;
  const int open_r = static_cast<int>(std::lround(options.open_radius_px * scale));
  const int close_r = static_cast<int>(std::lround(options.close_radius_px * scale));
  if (open_r > 0) cv::morphologyEx(tool, tool, cv::MORPH_OPEN, Disk(open_r));
  // Highlights next to instrument pixels are filled by the closing; isolated ones (on tissue)
  // stay background.
  if (close_r > 0) cv::morphologyEx(tool, tool, cv::MORPH_CLOSE, Disk(close_r));
  RemoveSmallComponents(tool, static_cast<int>(options.min_area_fraction * bgr.total()));
  FillHoles(tool);
  return tool;
}

}  // namespace endoscale
