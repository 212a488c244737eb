#pragma once

#include <optional>
#include <vector>

#include "endoscale/core/status.h"

namespace cv {
class Mat;
}

namespace endoscale {

// Depth metrics of Eigen et al. 2014, over the pixels with 0 < gt <= max_depth_mm and a known
// prediction (pred > 0), both in millimetres:
//   abs_rel  = mean |p - g| / g           sq_rel = mean (p - g)^2 / g   (mm)
//   rmse     = sqrt(mean (p - g)^2) (mm)  rmse_log = sqrt(mean (ln p - ln g)^2)
//   mae      = mean |p - g| (mm)          a_k = fraction with max(p/g, g/p) < 1.25^k
// With median scaling the prediction is first multiplied by ratio = median(g) / median(p)
// over the counted pixels (the usual protocol for relative depth); without, it is used as is.
struct DepthMetrics {
  double abs_rel = 0, sq_rel = 0, rmse = 0, rmse_log = 0, mae = 0;
  double a1 = 0, a2 = 0, a3 = 0;
  double ratio = 1;       // the median-scaling ratio applied (1 without)
  long long counted = 0;  // pixels counted
  long long unknown = 0;  // valid-gt pixels the prediction left unknown (pred <= 0)
};

struct DepthMetricsOptions {
  double max_depth_mm = 150;
  bool median_scaling = false;
  void Check() const;  // throws InputError naming the field
};

// Over paired values (same length). Fails (kInsufficientData) when no pixel counts.
Expected<DepthMetrics> ComputeDepthMetrics(const std::vector<float>& pred_mm,
                                           const std::vector<float>& gt_mm,
                                           const DepthMetricsOptions& options = {});

// Over two single-channel float images of the same size (CV_32F); throws InputError when the
// sizes or types differ.
Expected<DepthMetrics> ComputeDepthMetrics(const cv::Mat& pred_mm, const cv::Mat& gt_mm,
                                           const DepthMetricsOptions& options = {});

// How far a relative depth map puts the instrument's shaft from where it puts the tissue. With
// s = gt / pred per pixel (pixels with 0 < gt <= max_depth_mm and pred > 0, in any units),
//   bias = ln( median of s over the shaft (label 1) / median of s over the tissue (label 0) ),
// the shaft eroded by shaft_erode_px (an ellipse, as the pipeline's scale samples are:
// ShaftSamplingOptions::erode_px, run/metric_depth.h; at the silhouette the map is smooth where
// the truth steps, and on a thin shaft those pixels would move the median). 0 when the map's
// shaft agrees with its tissue; a scale fitted on the shaft alone is off the tissue's by the
// factor exp(bias), so the pipeline's scale factor median(gt) / median(metric) comes out near
// exp(-bias) (the sign build/bench/scale_sample_bias prints). nullopt when the (eroded) shaft or
// the tissue has fewer than min_pixels counted pixels. Throws InputError when the sizes differ
// or the types are not CV_32F, CV_32F, CV_8U.
std::optional<double> ShaftToTissueLogBias(const cv::Mat& pred, const cv::Mat& gt_mm,
                                           const cv::Mat& labels, double max_depth_mm = 150,
                                           int min_pixels = 50, int shaft_erode_px = 2);

}  // namespace endoscale
