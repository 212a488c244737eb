#include "endoscale/depth/guided_fusion.h"

#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc/edge_filter.hpp>

#include "endoscale/core/errors.h"

namespace endoscale {

void GuidedFusionOptions::Check() const {
  if (radius < 1) throw InputError("--fusion-radius", "must be >= 1");
  if (!(eps > 0)) throw InputError("--fusion-eps", "must be > 0");
  if (output_size.width < 0 || output_size.height < 0) {
    throw InputError("fusion output size", "must not be negative");
  }
}

namespace {

// Median of a float map's finite positive values, by histogram-free selection on a copy.
double MapMedian(const cv::Mat& m, const char* what) {
  std::vector<float> v;
  v.reserve(m.total());
  for (int r = 0; r < m.rows; ++r) {
    const float* p = m.ptr<float>(r);
    for (int c = 0; c < m.cols; ++c) {
      if (std::isfinite(p[c]) && p[c] > 0) v.push_back(p[c]);
    }
  }
  if (v.empty()) throw InputError(what, "has no positive value to normalise by");
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

cv::Mat ToSize(const cv::Mat& m, cv::Size size) {
  if (m.size() == size) return m;
  cv::Mat out;
  cv::resize(m, out, size, 0, 0, cv::INTER_LINEAR);
  return out;
}

}  // namespace

cv::Mat FuseMultiResolution(const cv::Mat& low, const cv::Mat& high,
                            const GuidedFusionOptions& options) {
  options.Check();
  for (const auto& [m, name] :
       {std::pair{&low, "low-resolution map"}, {&high, "high-resolution map"}}) {
    if (m->empty() || m->type() != CV_32F) throw InputError(name, "must be a non-empty CV_32F map");
  }
  const cv::Size size = options.output_size.area() > 0 ? options.output_size : high.size();
  const bool low_guides = options.guide == FusionGuide::kLowGuidesHigh;
  const cv::Mat guide = ToSize(low_guides ? low : high, size);
  const cv::Mat src = ToSize(low_guides ? high : low, size);
  // Normalised to unit median, eps means the same for any network's output scale.
  const double guide_scale = MapMedian(guide, "fusion guide");
  const double src_scale = MapMedian(src, "fusion input");
  cv::Mat fused;
  cv::ximgproc::guidedFilter(guide / guide_scale, src / src_scale, fused, options.radius,
                             options.eps);
  return fused * src_scale;
}

}  // namespace endoscale
