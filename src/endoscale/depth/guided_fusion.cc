#include "endoscale/depth/guided_fusion.h"

#include <opencv2/imgproc.hpp>
#include <opencv2/ximgproc/edge_filter.hpp>

#include "endoscale/core/errors.h"

namespace endoscale {

void GuidedFusionOptions::Check() const {
  if (radius < 1) throw OptionError("GuidedFusionOptions.radius", "must be >= 1");
  if (!(eps > 0)) throw OptionError("GuidedFusionOptions.eps", "must be > 0");
  if (output_size.width < 0 || output_size.height < 0) {
    throw InputError("fusion output size", "must not be negative");
  }
}

namespace {

// The mean of a map, to bring it to unit scale; it must be positive (a disparity or a depth).
double MapScale(const cv::Mat& m, const char* what) {
  const double mean = cv::mean(m)[0];
  if (!(mean > 0) || !std::isfinite(mean)) {
    throw InputError(what, "has no positive mean to normalise by");
  }
  return mean;
}

}  // namespace

cv::Mat ResizedBilinear(const cv::Mat& map, cv::Size size) {
  if (map.size() == size) return map;
  cv::Mat out;
  cv::resize(map, out, size, 0, 0, cv::INTER_LINEAR);
  return out;
}

cv::Mat FuseMultiResolution(const cv::Mat& low, const cv::Mat& high,
                            const GuidedFusionOptions& options) {
  options.Check();
  for (const auto& [m, name] :
       {std::pair{&low, "low-resolution map"}, {&high, "high-resolution map"}}) {
    if (m->empty() || m->type() != CV_32F) throw InputError(name, "must be a non-empty CV_32F map");
  }
  const cv::Size size = options.output_size.area() > 0 ? options.output_size : high.size();
  const bool low_guides = options.guide == FusionGuide::kLowGuidesHigh;
  const cv::Mat guide = ResizedBilinear(low_guides ? low : high, size);
  const cv::Mat src = ResizedBilinear(low_guides ? high : low, size);
  // eps is relative: it means the same for any network's output scale. The filter is linear in
  // the filtered map and, with eps scaled by the square of the guide's scale, invariant to the
  // guide's scale, so filtering (I / s, p / t) with eps equals filtering (I, p) with eps s^2,
  // divided by t: no normalised copies are needed.
  const double guide_scale = MapScale(guide, "fusion guide");
  MapScale(src, "fusion input");  // checks that the filtered map is positive too
  cv::Mat fused;
  cv::ximgproc::guidedFilter(guide, src, fused, options.radius,
                             options.eps * guide_scale * guide_scale);
  return fused;
}

}  // namespace endoscale
