#pragma once

// From a relative depth map and the instruments' poses to metric depth (mm): the shaft's
// surface depths, known from the closed-form geometry, are the samples of the fit
// D = eta * f(z) + gamma (geometry/scale_fit.h), and every pixel's depth follows from D.

#include <opencv2/core/mat.hpp>
#include <optional>
#include <string>
#include <vector>

#include "endoscale/core/camera.h"
#include "endoscale/geometry/scale_fit.h"
#include "endoscale/geometry/shaft_depth_profile.h"
#include "endoscale/pose/instrument_pose.h"
#include "endoscale/record/frame_record.h"  // ScaleSource, ScaleTrackerState

namespace endoscale {

struct ShaftSamplingOptions {
  int stride_px = 2;         // every n-th shaft pixel in u and v
  int erode_px = 2;          // stay this far inside the shaft mask (its edge pixels mix tissue)
  double behind_tip_mm = 0;  // keep surface points at least this far behind the tip
  // Weight of an instrument's samples: 1 / (1 + (direction_std / quality_deg)^2), so a pose
  // whose axis is uncertain to quality_deg counts half.
  double quality_deg = 1.0;
  // Samples are grouped by instrument and by this length of shaft (mm, from the tip): the
  // network's error is smooth along the shaft, so the scale's uncertainty counts segments.
  double segment_mm = 10;
  void Check() const;  // throws InputError naming the field
};

// Scale samples from the shaft of each solved instrument (status ok): for each sampled shaft
// pixel, the ray/cylinder depth z of its undistorted ray (mm) and the relative value D of
// `relative` (CV_32F, the camera's size) there, with the instrument's index and the group of its
// shaft segment (ScaleSample::group). Pixels whose ray misses the cylinder, lie
// beyond the tip (beyond InstrumentPose::cylinder_end_axial_mm, which on binary masks may
// include the clevis' collar), or whose D is not finite and positive are skipped. Throws InputError
// when `relative` is not CV_32F of the camera's size.
std::vector<ScaleSample> SampleShaftDepths(const PoseEstimate& poses, const Camera& camera,
                                           const cv::Mat& relative,
                                           const ShaftSamplingOptions& options = {});

struct ShaftDepthCheckOptions {
  // An instrument whose pose has its shaft recede from the near half to the far half by more
  // than this (in log depth) beyond what the network sees (ShaftDepthProfile::disagreement below
  // -max_log_disagreement) is refused; 0: no check. One-sided, as the errors are
  // (bench/pose_uncertainty_coverage, seeds 1-3, the shipped depth model; docs/results.md): the
  // poses off by over 10 deg or 20 mm are tilted away from the camera by a shadow or highlight
  // in the mask (-0.1 to -0.9), while good poses lie at -0.13 to +0.21 (the network sees many
  // shafts recede more than they do, few less). 0.15: 1.5 times seed 1's largest value on a
  // good pose (0.103); the plausible poses of the real EndoNeRF video reach -0.11, its
  // shadow-tilted ones -0.13 to -0.21.
  double max_log_disagreement = 0.15;
  ShaftDepthProfileOptions profile;
  void Check() const;  // throws InputError naming the field
};

// Refuses the solved instruments (status ok) of `poses` that the relative map contradicts:
// those whose CompareShaftDepthProfile over `samples` (SampleShaftDepths of these poses, in
// `space`) has disagreement() < -options.max_log_disagreement (the pose recedes more than the
// map sees; never when the limit is 0) get Status::kInconsistent, with the two changes in the
// reason, and their samples are removed from `samples`. Each compared instrument gets its
// InstrumentPose::shaft_depth_disagreement; one with too few samples is kept (no evidence
// either way). When no instrument is left ok, poses.status becomes kInconsistent with the first
// refusal's reason. Meant for maps proportional in their space (ScaleModel::kScale): an affine
// map's shift bends the profile. Returns each instrument's profile (nullopt where it was not
// compared: not ok, or too few samples). Throws InputError for bad options.
std::vector<std::optional<ShaftDepthProfile>> RefuseInconsistentShafts(
    PoseEstimate& poses, std::vector<ScaleSample>& samples, DepthSpace space,
    const ShaftDepthCheckOptions& options = {});

// The metric depth map: z = fit.MetricDepth(D) per pixel (CV_32F, mm), 0 where unknown (D not
// finite, or z outside (0, max_depth_mm]).
cv::Mat ApplyScale(const cv::Mat& relative, const ScaleFit& fit, double max_depth_mm);

// The uncertainty of log(eta) that the poses' own uncertainty gives a proportional fit over
// `samples` (SampleShaftDepths of `poses`). A sample's depth z comes from its instrument's
// axis, so an axis displaced by delta across itself moves the shaft's surface along the line of
// sight, and every depth of that shaft, by about delta . r (r the unit ray). Per instrument i,
// at its samples' weighted mean axial coordinate s_i (camera frame, mm):
//   Sigma_p(s_i) = Sigma_pp + ds (Sigma_pa + Sigma_ap) + ds^2 Sigma_aa,  ds = s_i - s_ref,
//   from InstrumentPose::uncertainty.covariance over (a, p(s_ref)), s_ref its
//   uncertainty_axial_mm;
//   sigma_i = sqrt(r^T P Sigma_p(s_i) P r) / |p(s_i)|,  P = I - a a^T (a shift along the axis
//   moves no depth), r = p(s_i) / |p(s_i)|;
// combined as for a weighted mean of independent instruments, W_i the sum of i's sample
// weights: sigma^2 = sum W_i^2 sigma_i^2 / (sum W_i)^2. A 1 deg axis error about the tip, 20 mm
// from the samples at 60 mm, is about 0.006. Returns 0 when no sample has weight.
double PoseLogScaleStd(const PoseEstimate& poses, const std::vector<ScaleSample>& samples);

// A fit made on `reference` carried to `target`, another relative map of the same frame, of the
// same kind and size (with fusion: the low-resolution pass and the fused map). Through the
// scene, the pixels where `mask` is 0 and both maps are finite and positive:
//   k = median(reference / target),  eta_target = eta / k,  gamma_target = gamma / k,
// which holds in either space where the maps are proportional over the scene (D_ref = k D).
// The scale is for the scene; the tool's pixels are where the two maps differ. Sets
// reference_ratio to k. Returns nullopt when fewer than `min_pixels` scene pixels are usable.
// Throws InputError for maps or a mask of different sizes or types other than CV_32F / CV_8U.
std::optional<ScaleFit> TransferScaleToMap(const ScaleFit& fit, const cv::Mat& reference,
                                           const cv::Mat& target, const cv::Mat& mask,
                                           int min_pixels = 100);

// One frame's own scale: poses from the mask, shaft samples, the fit.
struct FrameScaleOptions {
  InstrumentPoseOptions pose;
  ShaftSamplingOptions sampling;
  ScaleFitOptions fit;  // fit.space is set by SolveFrameScale from its relative_space
  // Poses the relative map contradicts are refused before the fit (RefuseInconsistentShafts;
  // not for fit.model kAffine).
  ShaftDepthCheckOptions shaft_check;
  // A fit is refused when it puts the relative map's median pixel outside this depth range
  // (mm): a near-zero eta or a gamma beyond the map's values fits the shaft and sends the
  // rest of the scene to millimetres or metres.
  double min_plausible_depth_mm = 2, max_plausible_depth_mm = 1000;
  // A fit whose samples disagree so much that its log-scale std exceeds this is refused as
  // uncertain: on rendered scenes with true labels, that is a wrong pose (a tool close to the
  // camera, solved with status ok) rather than the network's error (0.01-0.03).
  double max_log_std = 0.1;
  void Check() const;  // throws InputError naming the field
};

// Why `fit` is implausible for `relative` (the metric depth of the map's median finite,
// positive value outside [min_mm, max_mm], or unknown), or an empty string when it is not.
std::string ImplausibleScaleReason(const ScaleFit& fit, const cv::Mat& relative, double min_mm,
                                   double max_mm);

struct FrameScale {
  PoseEstimate poses;
  std::vector<ScaleSample> samples;
  std::optional<ScaleFit> fit;  // absent when no instrument gave a usable scale...
  std::string failure;          // ...and why
};

// Solves the instruments' poses on `mask` (and `image` for edge refinement when not empty),
// samples their shafts in `relative`, refuses the poses it contradicts (options.shaft_check)
// and fits the scale (options.fit.model) in `relative_space`: kInverseDepth for a
// disparity-like map, kDepth for a depth-like one. Expected failures (no tool, degenerate or
// inconsistent poses, too few samples, a non-positive eta, an uncertain or implausible scale)
// leave `fit` empty with a reason. `field_stop`: what the lens sees, as the segmenter of
// `image` found it (EstimateInstrumentPoses). Throws InputError for sizes that differ from the
// calibration's.
FrameScale SolveFrameScale(const cv::Mat& mask, const cv::Mat& image, const cv::Mat& relative,
                           DepthSpace relative_space, const Camera& camera,
                           const FrameScaleOptions& options = {},
                           const cv::Mat& field_stop = cv::Mat());

struct ScaleTrackerOptions {
  // A scalar Kalman filter of x = log(eta), whose process noise is set by a time constant: a
  // frame whose fit is as uncertain as nominal_log_std moves the settled filter by
  // alpha = 1 - exp(-1 / T) of its innovation, i.e. the process variance per frame is
  //   q = alpha^2 / (1 - alpha) * nominal_log_std^2
  // (the steady state of P- = P+ + q, K = P- / (P- + R), P+ = (1 - K) P-, with K = alpha).
  // A more certain frame moves it more, a doubtful one less. 0 makes frames independent
  // (each frame's own fit, nothing carried): for networks whose scale is not consistent over
  // frames.
  double time_constant_frames = 5;
  double nominal_log_std = 0.03;
  // A fit whose innovation exceeds this many standard deviations (sqrt(P- + R)) is an
  // outlier: rejected, and the filtered scale is carried...
  double outlier_sigmas = 3;
  // ...unless this many outliers come in a row: then the scene has changed and the tracker
  // restarts from the new fit.
  int restart_after_outliers = 3;
  // The relative map's own error of scale between the shaft's pixels and the rest of the scene
  // (a network sees the tool a little nearer or farther than the tissue beside it): no shaft
  // sample shows it, and filtering does not average it out, as it persists over a scene's
  // frames. Added in quadrature to the applied scale's log_std (TrackedScale::fit: the
  // record's scale.log_std), not to the filter's state, its weights or its outlier test.
  // The scale's errors also hold a pose's error of distance, common to its shaft's samples.
  // Measured end to end on rendered video (bench/scale_uncertainty_coverage.py, the shipped
  // depth model, docs/results.md): 90 % of the errors within 2 sigma needed 0.065-0.072 with
  // the lite U-Net's poses and 0.084-0.105 with the colour segmenter's (seed 2); 0.1 chosen
  // there for the colour segmenter, `run`'s default. Give your network's on your data.
  // 0: not added.
  double map_log_std = 0.1;
  void Check() const;  // throws InputError naming the field
  // q above (0 for independent frames).
  double ProcessVariance() const;
};

// The filter's state, ScaleTrackerState, is the record's (record/frame_record.h): what a
// resumed run restores from the last finished frame's record.

struct TrackedScale {
  ScaleSource source = ScaleSource::kNone;
  ScaleFit fit;          // the scale to apply (filtered), when source != kNone; its log_std is
                         // the filter's (growing with every carried frame) with map_log_std
                         // and, for an outlier, the rejected fit's distance (Update)
  bool outlier = false;  // this frame's own fit was rejected as an outlier
  double innovation_sigmas = 0;  // |y - x| / sqrt(P- + R) of this frame's fit (0 without one)
};

class ScaleTracker {
 public:
  explicit ScaleTracker(const ScaleTrackerOptions& options = {},
                        const ScaleTrackerState& state = {});
  // Feeds one frame: its own fit (if any), whose log_std is the measurement's uncertainty.
  // The applied scale's log_std is the filter's (or the frame's) with options.map_log_std,
  // and for an outlier (its fit rejected, the filter's scale carried) also d^2 / 2, d the log
  // of the rejected fit's eta over the carried one: either may be the wrong one.
  TrackedScale Update(const std::optional<ScaleFit>& frame_fit);
  const ScaleTrackerState& state() const { return state_; }

 private:
  TrackedScale Filter(const std::optional<ScaleFit>& frame_fit);
  ScaleTrackerOptions options_;
  ScaleTrackerState state_;
};

}  // namespace endoscale
