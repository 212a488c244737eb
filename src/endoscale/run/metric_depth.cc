#include "endoscale/run/metric_depth.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <utility>

#include "endoscale/core/errors.h"
#include "endoscale/core/statistics.h"

namespace endoscale {

void ShaftSamplingOptions::Check() const {
  if (stride_px < 1) throw InputError("ShaftSamplingOptions", "stride_px must be >= 1");
  if (erode_px < 0) throw InputError("ShaftSamplingOptions", "erode_px must be >= 0");
  if (!(quality_deg > 0)) throw InputError("ShaftSamplingOptions", "quality_deg must be > 0");
  if (!(segment_mm > 0)) throw InputError("ShaftSamplingOptions", "segment_mm must be > 0");
}

void ScaleTrackerOptions::Check() const {
  if (!(time_constant_frames >= 0) || !std::isfinite(time_constant_frames)) {
    throw OptionError("ScaleTrackerOptions.time_constant_frames", "must be >= 0 frames");
  }
  if (!(nominal_log_std > 0)) {
    throw InputError("ScaleTrackerOptions", "nominal_log_std must be > 0");
  }
  if (!(outlier_sigmas > 0)) throw InputError("ScaleTrackerOptions", "outlier_sigmas must be > 0");
  if (restart_after_outliers < 1) {
    throw InputError("ScaleTrackerOptions", "restart_after_outliers must be >= 1");
  }
  if (!(map_log_std >= 0) || !std::isfinite(map_log_std)) {
    throw OptionError("ScaleTrackerOptions.map_log_std", "must be >= 0 (log, 1 sigma)");
  }
}

namespace {

// Group ids: instrument * kGroupsPerInstrument + the shaft segment (a shaft crosses the image in
// far fewer segments than this, on either side of its tip).
constexpr int kGroupsPerInstrument = 1 << 16;

void CheckRelativeMap(const cv::Mat& relative, const Camera& camera) {
  if (relative.type() != CV_32F || relative.cols != camera.width() ||
      relative.rows != camera.height()) {
    throw InputError("relative depth", "must be a float map of the calibration's size " +
                                           std::to_string(camera.width()) + "x" +
                                           std::to_string(camera.height()) + ", got " +
                                           std::to_string(relative.cols) + "x" +
                                           std::to_string(relative.rows));
  }
}

}  // namespace

void ShaftDepthCheckOptions::Check() const {
  if (!(max_log_disagreement >= 0) || !std::isfinite(max_log_disagreement)) {
    throw OptionError("ShaftDepthCheckOptions.max_log_disagreement", "must be >= 0 (0: no check)");
  }
  profile.Check();
}

std::vector<std::optional<ShaftDepthProfile>> RefuseInconsistentShafts(
    PoseEstimate& poses, std::vector<ScaleSample>& samples, DepthSpace space,
    const ShaftDepthCheckOptions& options) {
  options.Check();
  std::vector<std::optional<ShaftDepthProfile>> profiles(poses.instruments.size());
  std::vector<bool> refused(poses.instruments.size(), false);
  std::string first_reason;
  for (size_t i = 0; i < poses.instruments.size(); ++i) {
    InstrumentPose& pose = poses.instruments[i];
    if (pose.status != Status::kOk) continue;
    const auto profile =
        CompareShaftDepthProfile(samples, static_cast<int>(i), space, options.profile);
    if (!profile) continue;
    profiles[i] = *profile;
    pose.shaft_depth_disagreement = profile->disagreement();
    if (options.max_log_disagreement == 0 ||
        profile->disagreement() >= -options.max_log_disagreement) {
      continue;
    }
    char reason[260];
    std::snprintf(reason, sizeof(reason),
                  "the depth network contradicts the pose: from the shaft's near half to its far "
                  "half the pose has it recede by %+.0f %%, the network by %+.0f %% (their logs "
                  "differ by %.3f, limit %.3f): a wrong mask, e.g. a shadow taken for the shaft",
                  100 * std::expm1(profile->pose_log_change),
                  100 * std::expm1(profile->network_log_change), -profile->disagreement(),
                  options.max_log_disagreement);
    pose.status = Status::kInconsistent;
    pose.reason = reason;
    if (first_reason.empty()) first_reason = reason;
    refused[i] = true;
  }
  if (first_reason.empty()) return profiles;
  samples.erase(std::remove_if(samples.begin(), samples.end(),
                               [&](const ScaleSample& s) {
                                 return s.instrument >= 0 &&
                                        s.instrument < static_cast<int>(refused.size()) &&
                                        refused[s.instrument];
                               }),
                samples.end());
  const bool any_ok = std::any_of(poses.instruments.begin(), poses.instruments.end(),
                                  [](const InstrumentPose& p) { return p.status == Status::kOk; });
  if (!any_ok) {
    poses.status = Status::kInconsistent;
    poses.reason = first_reason;
  }
  return profiles;
}

void FrameScaleOptions::Check() const {
  pose.Check();
  sampling.Check();
  fit.Check();
  shaft_check.Check();
  if (!(min_plausible_depth_mm > 0 && max_plausible_depth_mm > min_plausible_depth_mm)) {
    throw InputError("FrameScaleOptions",
                     "need 0 < min_plausible_depth_mm < max_plausible_depth_mm");
  }
  if (!(max_log_std > 0)) throw InputError("FrameScaleOptions", "max_log_std must be > 0");
}

std::string ImplausibleScaleReason(const ScaleFit& fit, const cv::Mat& relative, double min_mm,
                                   double max_mm) {
  std::vector<double> values;
  values.reserve(relative.total() / 16 + 1);
  for (int v = 0; v < relative.rows; v += 4) {
    const float* row = relative.ptr<float>(v);
    for (int u = 0; u < relative.cols; u += 4) {
      if (std::isfinite(row[u]) && row[u] > 0) values.push_back(row[u]);
    }
  }
  if (values.empty()) return "the relative map has no positive value";
  const double z = fit.MetricDepth(Median(values));
  if (z >= min_mm && z <= max_mm) return {};
  char buf[160];
  std::snprintf(buf, sizeof(buf),
                "implausible scale: it puts the map's median pixel at %.4g mm (outside %g-%g mm)",
                z, min_mm, max_mm);
  return buf;
}

FrameScale SolveFrameScale(const cv::Mat& mask, const cv::Mat& image, const cv::Mat& relative,
                           DepthSpace relative_space, const Camera& camera,
                           const FrameScaleOptions& options, const cv::Mat& field_stop) {
  options.Check();
  CheckRelativeMap(relative, camera);  // on every frame, whether or not it has a tool
  FrameScale out;
  out.poses = EstimateInstrumentPoses(mask, camera, image, options.pose, field_stop);
  if (out.poses.status != Status::kOk) {
    out.failure = out.poses.reason;
    return out;
  }
  out.samples = SampleShaftDepths(out.poses, camera, relative, options.sampling);
  if (options.fit.model == ScaleModel::kScale) {
    RefuseInconsistentShafts(out.poses, out.samples, relative_space, options.shaft_check);
    if (out.poses.status != Status::kOk) {
      out.failure = out.poses.reason;
      return out;
    }
  }
  ScaleFitOptions fit_options = options.fit;
  fit_options.space = relative_space;
  auto fit = FitScale(out.samples, fit_options);
  if (!fit) {
    out.failure = fit.error().reason;
    return out;
  }
  if (fit->log_std > options.max_log_std) {
    char reason[200];
    std::snprintf(reason, sizeof(reason),
                  "uncertain scale: its %d sample groups disagree (log std %.3f > %.3f): a wrong "
                  "pose or a broken map",
                  fit->groups, fit->log_std, options.max_log_std);
    out.failure = reason;
    return out;
  }
  // The samples' scatter does not show an axis that is off as a whole: the poses' own
  // uncertainty is added (after the refusal above, which is about the samples' disagreement).
  fit->pose_log_std = PoseLogScaleStd(out.poses, out.samples);
  fit->log_std = std::hypot(fit->log_std, fit->pose_log_std);
  out.failure = ImplausibleScaleReason(*fit, relative, options.min_plausible_depth_mm,
                                       options.max_plausible_depth_mm);
  if (out.failure.empty()) out.fit = *fit;
  return out;
}

std::vector<ScaleSample> SampleShaftDepths(const PoseEstimate& poses, const Camera& camera,
                                           const cv::Mat& relative,
                                           const ShaftSamplingOptions& options) {
  options.Check();
  CheckRelativeMap(relative, camera);
  ENDOSCALE_CHECK(poses.masks.size() == poses.instruments.size(), "one mask per instrument");
  std::vector<ScaleSample> samples;
  for (size_t i = 0; i < poses.instruments.size(); ++i) {
    const InstrumentPose& pose = poses.instruments[i];
    if (pose.status != Status::kOk || !pose.axis_solved) continue;
    const InstrumentMask& mask = poses.masks[i];
    cv::Mat inner = mask.shaft;
    if (options.erode_px > 0) {
      cv::erode(mask.shaft, inner,
                cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * options.erode_px + 1,
                                                                      2 * options.erode_px + 1)));
    }
    std::vector<Eigen::Vector2d> px;
    for (int v = 0; v < inner.rows; v += options.stride_px) {
      const uint8_t* row = inner.ptr<uint8_t>(v);
      for (int u = 0; u < inner.cols; u += options.stride_px) {
        if (row[u]) px.emplace_back(u + mask.roi.x, v + mask.roi.y);
      }
    }
    const double weight =
        1.0 / (1.0 + std::pow(pose.uncertainty.direction_std_deg / options.quality_deg, 2));
    // Up to where the mask's pixels lie on the cylinder: the tip, or past it over the clevis'
    // collar on a binary mask (InstrumentPose::cylinder_end_axial_mm).
    const bool has_tip = pose.cylinder_end_axial_mm.has_value();
    const double s_tip = pose.cylinder_end_axial_mm.value_or(0.0);
    const std::vector<Eigen::Vector2d> rays = camera.PixelsToNormalized(px);
    for (size_t k = 0; k < px.size(); ++k) {
      const auto z = CylinderSurfaceDepth(pose.axis, rays[k]);
      if (!z || !(*z > 0)) continue;
      // The axis direction points from the tip back along the shaft.
      const Eigen::Vector3d p_cam = *z * Eigen::Vector3d(rays[k].x(), rays[k].y(), 1);
      const double axial_mm = pose.axis.AxialCoordinate(p_cam);
      const double s_from_tip = axial_mm - s_tip;
      if (has_tip && s_from_tip < options.behind_tip_mm) continue;
      const float d = relative.at<float>(static_cast<int>(px[k].y()), static_cast<int>(px[k].x()));
      if (!std::isfinite(d) || !(d > 0)) continue;
      const int segment = static_cast<int>(std::floor(s_from_tip / options.segment_mm));
      samples.push_back({d, *z, weight, static_cast<int>(i),
                         static_cast<int>(i) * kGroupsPerInstrument + segment, axial_mm});
    }
  }
  return samples;
}

double PoseLogScaleStd(const PoseEstimate& poses, const std::vector<ScaleSample>& samples) {
  const int n = static_cast<int>(poses.instruments.size());
  std::vector<double> weight(n, 0), weighted_axial(n, 0);
  for (const ScaleSample& s : samples) {
    ENDOSCALE_CHECK(s.instrument >= 0 && s.instrument < n, "a sample names one of the poses");
    weight[s.instrument] += s.weight;
    weighted_axial[s.instrument] += s.weight * s.axial_mm;
  }
  double total = 0, variance = 0;
  for (int i = 0; i < n; ++i) {
    if (!(weight[i] > 0)) continue;
    const InstrumentPose& pose = poses.instruments[i];
    const Eigen::Vector3d& a = pose.axis.direction;
    const double s = weighted_axial[i] / weight[i];
    const Eigen::Vector3d p = pose.axis.point + s * a;
    const double ds = s - pose.uncertainty_axial_mm;
    const Eigen::Matrix<double, 6, 6>& c = pose.uncertainty.covariance;  // (a, p(s_ref))
    const Eigen::Matrix3d cross = c.block<3, 3>(3, 0);                   // Cov(p, a)
    const Eigen::Matrix3d cov_p =
        c.block<3, 3>(3, 3) + ds * (cross + cross.transpose()) + ds * ds * c.block<3, 3>(0, 0);
    const Eigen::Vector3d r = p.normalized();
    const Eigen::Vector3d across = r - r.dot(a) * a;  // P r
    const double sigma = std::sqrt(std::max(0.0, across.dot(cov_p * across))) / p.norm();
    total += weight[i];
    variance += weight[i] * weight[i] * sigma * sigma;
  }
  return total > 0 ? std::sqrt(variance) / total : 0.0;
}

std::optional<ScaleFit> TransferScaleToMap(const ScaleFit& fit, const cv::Mat& reference,
                                           const cv::Mat& target, const cv::Mat& mask,
                                           int min_pixels) {
  if (reference.type() != CV_32F || target.type() != CV_32F || mask.type() != CV_8U ||
      reference.size() != target.size() || mask.size() != target.size()) {
    throw InputError("TransferScaleToMap",
                     "needs two CV_32F maps and a CV_8U mask of one size, got " +
                         std::to_string(reference.cols) + "x" + std::to_string(reference.rows) +
                         ", " + std::to_string(target.cols) + "x" + std::to_string(target.rows) +
                         " and " + std::to_string(mask.cols) + "x" + std::to_string(mask.rows));
  }
  std::vector<double> ratios;
  ratios.reserve(target.total());
  for (int y = 0; y < target.rows; ++y) {
    const float* r = reference.ptr<float>(y);
    const float* t = target.ptr<float>(y);
    const uint8_t* m = mask.ptr<uint8_t>(y);
    for (int x = 0; x < target.cols; ++x) {
      if (m[x] != 0 || !std::isfinite(r[x]) || !std::isfinite(t[x])) continue;
      if (r[x] > 0 && t[x] > 0) ratios.push_back(static_cast<double>(r[x]) / t[x]);
    }
  }
  if (static_cast<int>(ratios.size()) < std::max(1, min_pixels)) return std::nullopt;
  const double k = Quantile(std::move(ratios), 0.5);
  ScaleFit carried = fit;
  carried.eta = fit.eta / k;
  carried.gamma = fit.gamma / k;
  carried.reference_ratio = fit.reference_ratio * k;
  return carried;
}

cv::Mat ApplyScale(const cv::Mat& relative, const ScaleFit& fit, double max_depth_mm) {
  ENDOSCALE_CHECK(relative.type() == CV_32F, "relative depth must be CV_32F");
  cv::Mat depth(relative.size(), CV_32F);
  for (int v = 0; v < relative.rows; ++v) {
    const float* d = relative.ptr<float>(v);
    float* z = depth.ptr<float>(v);
    for (int u = 0; u < relative.cols; ++u) {
      const double m = std::isfinite(d[u]) ? fit.MetricDepth(d[u]) : 0.0;
      z[u] = (m > 0 && m <= max_depth_mm) ? static_cast<float>(m) : 0.f;
    }
  }
  return depth;
}

double ScaleTrackerOptions::ProcessVariance() const {
  if (time_constant_frames == 0) return 0;
  const double alpha = 1 - std::exp(-1 / time_constant_frames);
  return alpha * alpha / (1 - alpha) * nominal_log_std * nominal_log_std;
}

ScaleTracker::ScaleTracker(const ScaleTrackerOptions& options, const ScaleTrackerState& state)
    : options_(options), state_(state) {
  options_.Check();
  ENDOSCALE_CHECK(!state_.initialised || (std::isfinite(state_.log_eta) && state_.variance > 0),
                  "an initialised scale filter has a finite scale and a positive variance");
}

TrackedScale ScaleTracker::Update(const std::optional<ScaleFit>& frame_fit) {
  TrackedScale out = Filter(frame_fit);
  if (out.source == ScaleSource::kNone) return out;
  double variance = out.fit.log_std * out.fit.log_std + options_.map_log_std * options_.map_log_std;
  if (out.outlier) {
    // The frame's own fit, rejected, is a second place the scale may be: which of the two is
    // wrong (the filter's first fits, or this frame's pose) the scales alone cannot tell. The
    // two, equally likely, have a second moment of d^2 / 2 about the filter's scale.
    const double d = std::log(frame_fit->eta / out.fit.eta);
    variance += 0.5 * d * d;
  }
  out.fit.log_std = std::sqrt(variance);
  return out;
}

TrackedScale ScaleTracker::Filter(const std::optional<ScaleFit>& frame_fit) {
  TrackedScale out;
  const bool independent = options_.time_constant_frames == 0;
  // Predict: the scale may have drifted since the last frame.
  if (state_.initialised && !independent) state_.variance += options_.ProcessVariance();
  const auto filtered_fit = [&] {
    ScaleFit f;
    if (frame_fit) f = *frame_fit;  // keeps the frame's samples / residual / note
    f.eta = std::exp(state_.log_eta);
    f.gamma = state_.gamma;
    f.space = state_.space;
    f.model = state_.model;
    f.log_std = std::sqrt(state_.variance);
    return f;
  };
  if (!frame_fit) {
    if (!state_.initialised || independent) return out;  // kNone
    ++state_.carried_frames;
    out.source = ScaleSource::kCarried;
    out.fit = filtered_fit();
    return out;
  }
  ENDOSCALE_CHECK(frame_fit->eta > 0 && frame_fit->log_std > 0,
                  "a frame's scale fit has a positive eta and log_std");
  const double y = std::log(frame_fit->eta);
  const double r = frame_fit->log_std * frame_fit->log_std;
  const auto restart = [&] {
    state_.initialised = true;
    state_.log_eta = y;
    state_.variance = r;
    state_.gamma = frame_fit->gamma;
    state_.space = frame_fit->space;
    state_.model = frame_fit->model;
    state_.consecutive_outliers = 0;
    state_.carried_frames = 0;
    out.source = ScaleSource::kThisFrame;
    out.fit = *frame_fit;
    return out;
  };
  if (independent || !state_.initialised || state_.space != frame_fit->space ||
      state_.model != frame_fit->model) {
    return restart();
  }
  const double innovation_var = state_.variance + r;
  out.innovation_sigmas = std::abs(y - state_.log_eta) / std::sqrt(innovation_var);
  if (out.innovation_sigmas > options_.outlier_sigmas) {
    if (++state_.consecutive_outliers >= options_.restart_after_outliers) return restart();
    ++state_.carried_frames;
    out.source = ScaleSource::kCarried;
    out.outlier = true;
    out.fit = filtered_fit();
    return out;
  }
  const double gain = state_.variance / innovation_var;
  state_.log_eta += gain * (y - state_.log_eta);
  state_.gamma += gain * (frame_fit->gamma - state_.gamma);
  state_.variance *= 1 - gain;
  state_.consecutive_outliers = 0;
  state_.carried_frames = 0;
  out.source = ScaleSource::kThisFrame;
  out.fit = filtered_fit();
  return out;
}

}  // namespace endoscale
