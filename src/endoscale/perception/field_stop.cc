#include "endoscale/perception/field_stop.h"

#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "endoscale/core/errors.h"

namespace endoscale {

void FieldStopOptions::Check() const {
  if (dark_level < 1 || dark_level > 255) {
    throw InputError("FieldStopOptions", "dark_level must be in [1, 255]");
  }
  if (!(min_outside_fraction >= 0 && min_outside_fraction < 1)) {
    throw InputError("FieldStopOptions", "min_outside_fraction must be in [0, 1)");
  }
  if (!(min_convexity > 0 && min_convexity <= 1)) {
    throw InputError("FieldStopOptions", "min_convexity must be in (0, 1]");
  }
}

bool operator==(const FieldStopOptions& a, const FieldStopOptions& b) {
  return a.enabled == b.enabled && a.dark_level == b.dark_level &&
         a.min_outside_fraction == b.min_outside_fraction && a.min_convexity == b.min_convexity;
}

FieldStop DetectFieldStop(const cv::Mat& bgr, const FieldStopOptions& options) {
  options.Check();
  if (bgr.empty() || bgr.type() != CV_8UC3) throw InputError("image", "must be 8-bit BGR");
  FieldStop out;
  out.inside = cv::Mat(bgr.size(), CV_8U, cv::Scalar(255));
  if (!options.enabled) {
    out.note = "not looked for";
    return out;
  }
  std::vector<cv::Mat> channels;
  cv::split(bgr, channels);
  cv::Mat brightest = cv::max(cv::max(channels[0], channels[1]), channels[2]);
  cv::Mat dark = brightest < options.dark_level;
  // The unlit pixels reachable from the border: flood the dark mask from every border pixel.
  cv::Mat outside = cv::Mat::zeros(bgr.rows + 4, bgr.cols + 4, CV_8U);  // padded + 2
  cv::Mat padded;
  cv::copyMakeBorder(dark, padded, 1, 1, 1, 1, cv::BORDER_CONSTANT, cv::Scalar(255));
  cv::floodFill(padded, outside, cv::Point(0, 0), cv::Scalar(128), nullptr, cv::Scalar(0),
                cv::Scalar(0), 4 | cv::FLOODFILL_MASK_ONLY | (255 << 8));
  outside = outside(cv::Rect(2, 2, bgr.cols, bgr.rows)).clone();
  const double fraction = cv::countNonZero(outside) / static_cast<double>(bgr.total());
  const int w = bgr.cols - 1, h = bgr.rows - 1;
  const bool corners = outside.at<uint8_t>(0, 0) && outside.at<uint8_t>(0, w) &&
                       outside.at<uint8_t>(h, 0) && outside.at<uint8_t>(h, w);
  char note[160];
  if (fraction < options.min_outside_fraction || !corners) {
    std::snprintf(note, sizeof(note), "none: %.1f %% of the image unlit at its border%s",
                  100 * fraction, corners ? "" : ", not in all four corners");
    out.note = note;
    return out;
  }
  cv::Mat lit = outside == 0;
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(lit, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
  if (contours.empty()) {
    out.note = "none: nothing is lit";
    return out;
  }
  size_t largest = 0;
  for (size_t i = 1; i < contours.size(); ++i) {
    if (cv::contourArea(contours[i]) > cv::contourArea(contours[largest])) largest = i;
  }
  std::vector<cv::Point> hull;
  cv::convexHull(contours[largest], hull);
  const double hull_area = cv::contourArea(hull);
  const double convexity = hull_area > 0 ? cv::countNonZero(lit) / hull_area : 0;
  if (convexity < options.min_convexity) {
    std::snprintf(note, sizeof(note), "none: the lit region is not convex (%.3f < %.3f)", convexity,
                  options.min_convexity);
    out.note = note;
    return out;
  }
  cv::Mat hull_mask = cv::Mat::zeros(bgr.size(), CV_8U);
  cv::fillConvexPoly(hull_mask, hull, cv::Scalar(255));
  // The hull of pixel centres reaches a pixel past a digital circle's staircase: its outer ring
  // counts only where lit.
  cv::Mat core;
  cv::erode(hull_mask, core, cv::Mat(), cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
  out.inside = core | (hull_mask & lit);
  out.found = true;
  out.outside_fraction = 1 - cv::countNonZero(out.inside) / static_cast<double>(bgr.total());
  std::snprintf(note, sizeof(note), "found: %.1f %% of the image outside",
                100 * out.outside_fraction);
  out.note = note;
  return out;
}

}  // namespace endoscale
