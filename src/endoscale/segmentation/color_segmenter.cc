#include "endoscale/segmentation/color_segmenter.h"

#include <algorithm>
#include <cmath>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "endoscale/core/errors.h"
#include "endoscale/perception/binary_morphology.h"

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
  if (!(highlight_min_tool_fraction > 0 && highlight_min_tool_fraction <= 1)) {
    throw InputError("ColorSegmenterOptions", "highlight_min_tool_fraction must be in (0, 1]");
  }
  if (!(dark_min_red_ratio > 1 && dark_min_red_ratio <= 4))
    throw InputError("ColorSegmenterOptions", "dark_min_red_ratio must be in (1, 4]");
  if (open_radius_px < 0 || close_radius_px < 0) {
    throw InputError("ColorSegmenterOptions", "morphology radii must be >= 0");
  }
  if (!(min_area_fraction >= 0 && min_area_fraction < 1)) {
    throw InputError("ColorSegmenterOptions", "min_area_fraction must be in [0, 1)");
  }
  field_stop.Check();
}

namespace {

// The per-pixel tests in 16-bit integers, without division: saturation (mx - mn) / mx <= s is
// 256 (mx - mn) <= (256 s) mx. Every product fits in 16 bits (256 * 255 < 65536), and 16-bit
// lanes take twice the pixels of 32-bit ones per vector instruction (measured: 0.54 against
// 1.5 ms at 640x512 with SSE2).
struct PixelThresholds {
  uint16_t max_saturation256, highlight_saturation256, highlight_value, dark, border;
  uint16_t red_ratio64;  // 64, not 256: the ratio goes up to 4 and 64 * 4 * 255 < 65536
};

PixelThresholds ToPixelThresholds(const ColorSegmenterOptions& options) {
  const auto u16 = [](double x) { return static_cast<uint16_t>(x); };
  return {u16(std::lround(options.max_saturation * 256)),
          u16(std::lround(options.highlight_saturation * 256)),
          u16(std::ceil(options.highlight_value * 255)),
          u16(std::floor(options.dark_value * 255)),
          u16(std::floor(options.border_value * 255)),
          u16(std::lround(options.dark_min_red_ratio * 64))};
}

// Thresholds by value and __restrict pointers: without them the byte stores (which may alias
// anything) make the compiler reload the thresholds at every pixel instead of vectorising.
void ClassifyRow(const uint8_t* __restrict pb, const uint8_t* __restrict pg,
                 const uint8_t* __restrict pr, uint8_t* __restrict tool, uint8_t* __restrict dark,
                 uint8_t* __restrict highlight, int n, const PixelThresholds th) {
  for (int u = 0; u < n; ++u) {
    const uint16_t b = pb[u], g = pg[u], r = pr[u];
    const uint16_t gb = std::max(g, b);
    const uint16_t mx = std::max(r, gb), mn = std::min(r, std::min(g, b));
    const uint16_t chroma256 = static_cast<uint16_t>((mx - mn) << 8);
    const uint16_t grey_limit = static_cast<uint16_t>(th.max_saturation256 * mx);
    const uint16_t highlight_limit = static_cast<uint16_t>(th.highlight_saturation256 * mx);
    const uint16_t red_limit = static_cast<uint16_t>(th.red_ratio64 * gb);
    const bool is_highlight = (mx >= th.highlight_value) & (chroma256 <= highlight_limit);
    const bool red = (static_cast<uint16_t>(r << 6) >= red_limit) & (r > gb);
    const bool grey = chroma256 <= grey_limit;
    const bool dark_not_red = (mx <= th.dark) & !red;
    dark[u] = mx <= th.border ? 255 : 0;
    highlight[u] = is_highlight ? 255 : 0;
    tool[u] = ((!is_highlight) & (grey | dark_not_red)) ? 255 : 0;
  }
}

// Dark pixels reachable from the image border through dark pixels (8-connected), by flood
// fill from the border: its cost is the size of that region, where labelling every dark
// component cost a whole-image pass and more. Fills `dark` (255 / 0) itself.
cv::Mat DarkBorder(cv::Mat& dark) {
  constexpr uint8_t kReached = 128;
  const auto fill_from = [&dark](int u, int v) {
    if (dark.at<uint8_t>(v, u) == 255) {
      cv::floodFill(dark, cv::Point(u, v), cv::Scalar(kReached), nullptr, cv::Scalar(0),
                    cv::Scalar(0), 8);
    }
  };
  for (int u = 0; u < dark.cols; ++u) {
    fill_from(u, 0);
    fill_from(u, dark.rows - 1);
  }
  for (int v = 0; v < dark.rows; ++v) {
    fill_from(0, v);
    fill_from(dark.cols - 1, v);
  }
  return dark == kReached;
}

// The highlights the clean-up left undecided (`highlight` and not `tool`) whose surrounding
// pixels (their 8-neighbours outside them, within the image and inside the lens's view) are at
// least `min_tool_fraction` tool become tool. The closing fills highlights narrower than its
// disc, and hole filling those the tool encloses; neither reaches a highlight running along a
// shaft to the image border, which then splits the shaft's mask lengthwise into two thin
// shafts, each solved at about twice its distance (docs/results.md, "Does the scale's
// uncertainty cover its error?"). A highlight on tissue has tissue around most of it and stays
// background. Two things a real metal shaft adds (docs/results.md, "A shaft's highlight at
// the field stop"):
// - its highlight is speckled with grey pixels the opening removed; a highlight is therefore
//   taken with the non-tool pixels within `merge_radius` of it, so that the speckles do not
//   count as tissue around it nor split it into fragments;
// - it may run to the field stop; pixels outside the view (`in_view` 0) are neither tool nor
//   tissue, and are not counted.
void FillHighlightsAmongTool(cv::Mat& tool, const cv::Mat& highlight, const cv::Mat& in_view,
                             int merge_radius, double min_tool_fraction) {
  cv::Mat undecided = highlight & ~tool & in_view;
  if (cv::countNonZero(undecided) == 0) return;
  if (merge_radius > 0) undecided = DilateDisk(undecided, merge_radius) & ~tool & in_view;
  cv::Mat labels;
  const int count = cv::connectedComponents(undecided, labels, 8, CV_32S);
  // The pixels around them, found by a 3x3 dilation (vectorised) so that the loop below visits
  // those alone.
  cv::Mat around_mask;
  cv::dilate(undecided, around_mask, cv::Mat());
  around_mask &= ~undecided;
  std::vector<cv::Point> around_pixels;
  cv::findNonZero(around_mask, around_pixels);
  std::vector<int> around(count, 0), tool_around(count, 0);
  for (const cv::Point& p : around_pixels) {
    // A pixel next to two highlights counts for the first found: they are a pixel apart.
    int label = 0;
    for (int dv = -1; dv <= 1 && label == 0; ++dv) {
      for (int du = -1; du <= 1 && label == 0; ++du) {
        const int y = p.y + dv, x = p.x + du;
        if (y >= 0 && y < labels.rows && x >= 0 && x < labels.cols) label = labels.at<int>(y, x);
      }
    }
    if (label == 0 || in_view.at<uint8_t>(p) == 0) continue;
    ++around[label];
    if (tool.at<uint8_t>(p) != 0) ++tool_around[label];
  }
  std::vector<uint8_t> fill(count, 0);
  for (int k = 1; k < count; ++k) {
    fill[k] = around[k] > 0 && tool_around[k] >= min_tool_fraction * around[k] ? 255 : 0;
  }
  for (int v = 0; v < labels.rows; ++v) {
    for (int u = 0; u < labels.cols; ++u) {
      const int label = labels.at<int>(v, u);
      if (label != 0 && fill[label] != 0) tool.at<uint8_t>(v, u) = 255;
    }
  }
}

// The pixels inside or on a closed contour whose consecutive points are 8-neighbours, by Pick's
// theorem: area + boundary points / 2 + 1. Exact unless the contour touches itself (a one-pixel
// bridge is walked twice), where the bridge is counted twice.
double EnclosedPixels(const std::vector<cv::Point>& contour) {
  return cv::contourArea(contour) + 0.5 * static_cast<double>(contour.size()) + 1;
}

// Holes filled, then components enclosing fewer than `min_area` pixels (holes included)
// dropped, from the outer contours alone. Labelling the components (cv::connectedComponents,
// 1.2-1.4 ms at 640x512) cost three times this.
void FillHolesAndDropSmall(cv::Mat& mask, int min_area) {
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(mask, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
  contours.erase(std::remove_if(contours.begin(), contours.end(),
                                [min_area](const std::vector<cv::Point>& contour) {
                                  return EnclosedPixels(contour) < min_area;
                                }),
                 contours.end());
  mask.setTo(0);
  cv::drawContours(mask, contours, -1, cv::Scalar(255), cv::FILLED);
}

}  // namespace

cv::Mat SegmentInstrumentsByColor(const cv::Mat& bgr, const ColorSegmenterOptions& options) {
  FieldStop field_stop;
  return SegmentInstrumentsByColor(bgr, options, field_stop);
}

cv::Mat SegmentInstrumentsByColor(const cv::Mat& bgr, const ColorSegmenterOptions& options,
                                  FieldStop& field_stop) {
  options.Check();
  if (bgr.empty() || bgr.type() != CV_8UC3) {
    throw InputError("image", "the colour segmenter needs an 8-bit BGR image");
  }
  const PixelThresholds thresholds = ToPixelThresholds(options);
  cv::Mat planes[3];  // planar channels: a loop the compiler vectorises
  cv::split(bgr, planes);
  cv::Mat tool(bgr.size(), CV_8U), dark_mask(bgr.size(), CV_8U), highlight(bgr.size(), CV_8U);
  cv::parallel_for_(  // OpenCV's threads (cv::setNumThreads)
      cv::Range(0, bgr.rows),
      [&](const cv::Range& range) {
        for (int v = range.start; v < range.end; ++v) {
          ClassifyRow(planes[0].ptr<uint8_t>(v), planes[1].ptr<uint8_t>(v),
                      planes[2].ptr<uint8_t>(v), tool.ptr<uint8_t>(v), dark_mask.ptr<uint8_t>(v),
                      highlight.ptr<uint8_t>(v), bgr.cols, thresholds);
        }
      },
      4);
  // With a field stop, the dark frame and the vignetting along it are not instruments; without
  // one (a full-frame view) a dark region at the border may be a black shaft entering.
  field_stop = DetectFieldStop(bgr, options.field_stop);
  if (field_stop.found) tool.setTo(0, DarkBorder(dark_mask));

  const double scale = bgr.cols / 640.0;
  const int open_r = static_cast<int>(std::lround(options.open_radius_px * scale));
  const int close_r = static_cast<int>(std::lround(options.close_radius_px * scale));
  // Highlights next to instrument pixels are filled by the closing; isolated ones (on tissue)
  // stay background.
  OpenThenCloseDisk(tool, open_r, close_r);
  // Merged over the opening's radius: the grey speckles of a highlight are what it removed.
  FillHighlightsAmongTool(tool, highlight, field_stop.inside, open_r,
                          options.highlight_min_tool_fraction);
  FillHolesAndDropSmall(tool, static_cast<int>(options.min_area_fraction * bgr.total()));
  if (field_stop.found) tool.setTo(0, field_stop.inside == 0);  // the closing reached past it
  return tool;
}

}  // namespace endoscale
