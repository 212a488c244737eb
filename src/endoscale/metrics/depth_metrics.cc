#include "endoscale/metrics/depth_metrics.h"

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "endoscale/core/errors.h"
#include "endoscale/core/statistics.h"

namespace endoscale {
void DepthMetricsOptions::Check() const {
  if (!(max_depth_mm > 0)) throw OptionError("DepthMetricsOptions.max_depth_mm", "must be > 0");
}

Expected<DepthMetrics> ComputeDepthMetrics(const std::vector<float>& pred_mm,
                                           const std::vector<float>& gt_mm,
                                           const DepthMetricsOptions& options) {
  options.Check();
  ENDOSCALE_CHECK(pred_mm.size() == gt_mm.size(),
                  "pred and gt sizes differ: " << pred_mm.size() << " vs " << gt_mm.size());
  std::vector<double> p, g;
  DepthMetrics m;
  for (size_t i = 0; i < gt_mm.size(); ++i) {
    const double gi = gt_mm[i], pi = pred_mm[i];
    if (!(gi > 0 && gi <= options.max_depth_mm)) continue;
    if (!(pi > 0) || !std::isfinite(pi)) {
      ++m.unknown;
      continue;
    }
    p.push_back(pi);
    g.push_back(gi);
  }
  if (p.empty()) return Fail(Status::kInsufficientData, "no pixel with valid depth in both maps");
  if (options.median_scaling) {
    m.ratio = Median(g) / Median(p);
    for (double& v : p) v *= m.ratio;
  }
  const double n = static_cast<double>(p.size());
  double s_abs_rel = 0, s_sq_rel = 0, s_sq = 0, s_log = 0, s_abs = 0;
  long long c1 = 0, c2 = 0, c3 = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    const double d = p[i] - g[i];
    s_abs_rel += std::abs(d) / g[i];
    s_sq_rel += d * d / g[i];
    s_sq += d * d;
    const double dl = std::log(p[i]) - std::log(g[i]);
    s_log += dl * dl;
    s_abs += std::abs(d);
    const double thresh = std::max(p[i] / g[i], g[i] / p[i]);
    c1 += thresh < 1.25;
    c2 += thresh < 1.25 * 1.25;
    c3 += thresh < 1.25 * 1.25 * 1.25;
  }
  m.abs_rel = s_abs_rel / n;
  m.sq_rel = s_sq_rel / n;
  m.rmse = std::sqrt(s_sq / n);
  m.rmse_log = std::sqrt(s_log / n);
  m.mae = s_abs / n;
  m.a1 = c1 / n;
  m.a2 = c2 / n;
  m.a3 = c3 / n;
  m.counted = static_cast<long long>(p.size());
  return m;
}

Expected<DepthMetrics> ComputeDepthMetrics(const cv::Mat& pred_mm, const cv::Mat& gt_mm,
                                           const DepthMetricsOptions& options) {
  if (pred_mm.type() != CV_32F || gt_mm.type() != CV_32F) {
    throw InputError("depth metrics", "prediction and ground truth must be CV_32F images");
  }
  if (pred_mm.size() != gt_mm.size()) {
    throw InputError("depth metrics", "prediction is " + std::to_string(pred_mm.cols) + "x" +
                                          std::to_string(pred_mm.rows) + ", ground truth " +
                                          std::to_string(gt_mm.cols) + "x" +
                                          std::to_string(gt_mm.rows));
  }
  const cv::Mat p = pred_mm.isContinuous() ? pred_mm : pred_mm.clone();
  const cv::Mat g = gt_mm.isContinuous() ? gt_mm : gt_mm.clone();
  const size_t n = p.total();
  return ComputeDepthMetrics(std::vector<float>(p.ptr<float>(), p.ptr<float>() + n),
                             std::vector<float>(g.ptr<float>(), g.ptr<float>() + n), options);
}

std::optional<double> ShaftToTissueLogBias(const cv::Mat& pred, const cv::Mat& gt_mm,
                                           const cv::Mat& labels, double max_depth_mm,
                                           int min_pixels, int shaft_erode_px) {
  if (pred.type() != CV_32F || gt_mm.type() != CV_32F || labels.type() != CV_8U) {
    throw InputError("shaft bias", "expects CV_32F prediction and ground truth, CV_8U labels");
  }
  if (pred.size() != gt_mm.size() || labels.size() != gt_mm.size()) {
    throw InputError("shaft bias", "prediction, ground truth and labels differ in size");
  }
  cv::Mat inner_shaft = labels == 1;
  if (shaft_erode_px > 0) {
    const int side = 2 * shaft_erode_px + 1;
    cv::erode(inner_shaft, inner_shaft,
              cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(side, side)));
  }
  std::vector<double> shaft, tissue;
  for (int y = 0; y < gt_mm.rows; ++y) {
    const float* p = pred.ptr<float>(y);
    const float* g = gt_mm.ptr<float>(y);
    const uint8_t* l = labels.ptr<uint8_t>(y);
    const uint8_t* inner = inner_shaft.ptr<uint8_t>(y);
    for (int x = 0; x < gt_mm.cols; ++x) {
      if (!(g[x] > 0 && g[x] <= max_depth_mm && p[x] > 0)) continue;
      if (inner[x]) {
        shaft.push_back(static_cast<double>(g[x]) / p[x]);
      } else if (l[x] == 0) {
        tissue.push_back(static_cast<double>(g[x]) / p[x]);
      }
    }
  }
  if (static_cast<int>(shaft.size()) < min_pixels || static_cast<int>(tissue.size()) < min_pixels)
    return std::nullopt;
  return std::log(Median(shaft) / Median(tissue));
}

}  // namespace endoscale
