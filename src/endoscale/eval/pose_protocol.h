#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "endoscale/depth/depth_estimator.h"
#include "endoscale/geometry/shaft_depth_profile.h"
#include "endoscale/metrics/pose_errors.h"
#include "endoscale/pose/instrument_pose.h"
#include "endoscale/run/metric_depth.h"
#include "endoscale/segmentation/color_segmenter.h"
#include "endoscale/segmentation/segmenter.h"
#include "endoscale/synth/analytic_scene.h"
#include "endoscale/synth/synth_sequence.h"

namespace endoscale {

// The pose accuracy protocol: seeded random scenes of the analytic generator
// (RandomAnalyticScene), each rendered and solved from its true label mask (or a binary mask,
// or the mask plus the rendered image), with the errors against the true pose. Used by the
// tests, the benchmark and `endoscale demo`, so that they report the same numbers.
struct PoseProtocolOptions {
  int num_scenes = 200;
  uint64_t seed = 1;
  RandomSceneOptions scene;
  InstrumentPoseOptions pose;
  bool binary_mask = false;  // give the solver a tool / not-tool mask instead of part labels
  bool use_image = false;    // refine edges on the rendered image
  int supersampling = 4;     // for the rendered image
  void Check() const;
};

struct PoseProtocolResult {
  int scenes = 0;
  int solved = 0;                  // status ok with a tip
  std::vector<PoseErrors> errors;  // one per solved scene
  // The uncertainty each solved instrument reported (same order as errors): the direction's
  // 1-sigma angle and the tip's per-axis 1-sigma (InstrumentPose::uncertainty).
  std::vector<double> direction_std_deg;
  std::vector<Eigen::Vector3d> tip_std_mm;
  std::vector<InstrumentPose> poses;  // the solved estimates themselves (same order as errors)
  std::vector<Eigen::Vector3d> true_tips_mm;  // the matched truths' tips (camera frame, mm)
  // With a depth model: each solved instrument's shaft compared with the network's depth
  // (CompareShaftDepthProfile; empty where it had too few samples). Same order as errors.
  std::vector<std::optional<ShaftDepthProfile>> shaft_profiles;
  double median_angle_deg = 0, mean_angle_deg = 0;
  double mean_ori_x_deg = 0, mean_ori_y_deg = 0;
  Eigen::Vector3d mean_tip_abs_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d median_tip_abs_mm = Eigen::Vector3d::Zero();
  double mean_solve_ms = 0;  // EstimateInstrumentPoses only, rendering excluded
  double SuccessRate() const { return scenes > 0 ? static_cast<double>(solved) / scenes : 0; }
  // The fraction of solved instruments whose angle error is within k reported sigmas, and of
  // their tip coordinates (x, y, z pooled) whose error is within k of that axis' sigma.
  double AxisCoverage(double k) const;
  double TipCoverage(double k) const;
};

PoseProtocolResult RunPoseProtocol(const PoseProtocolOptions& options);

// The same protocol on the Embree renderer's sequences (synth_sequence.h): `frames_per_sequence`
// frames `frame_step` apart of each of `num_sequences` seeded sequences, every instrument of a
// frame matched with the solved estimate nearest its tip. The masks are the true labels, the
// true tool / not-tool mask, the colour segmenter's on the rendered image, or those of
// `segmenter` (MakeSegmenter: a network's part labels); with use_image
// the edges are refined on the image. solve times include the colour segmenter.
enum class RenderedMaskSource { kTrueLabels, kTrueBinary, kColorSegmenter, kSegmenter };
// What the rendered frames go through before they are segmented and solved, as real endoscope
// video does: nothing, JPEG at `quality` (an MJPG video's frames), or an H.264 video of the
// sequence's frames (FFmpeg's default settings; written and read back by OpenCV).
enum class FrameCodec { kNone, kJpeg, kH264 };
struct RenderedPoseProtocolOptions {
  int num_sequences = 10;
  int frames_per_sequence = 3;
  int frame_step = 10;
  uint64_t seed = 1;
  SynthSequenceOptions sequence;
  InstrumentPoseOptions pose;
  RenderedMaskSource masks = RenderedMaskSource::kTrueLabels;
  ColorSegmenterOptions color;
  SegmenterOptions segmenter;  // kSegmenter: e.g. the lite U-Net's part labels
  bool use_image = false;
  FrameCodec codec = FrameCodec::kNone;
  int jpeg_quality = 75;  // 1-100, for kJpeg
  // A relative-depth model (LoadRelativeDepthModel's path; empty: none). With one, each frame's
  // relative depth (after the codec) is predicted, every solved shaft's profile compared with it
  // (PoseProtocolResult::shaft_profiles), and the poses it contradicts refused as `run` refuses
  // them (RefuseInconsistentShafts with shaft_check: they are not counted as solved).
  std::string depth_model;
  DepthEstimatorOptions depth;
  ShaftSamplingOptions sampling;
  ShaftDepthCheckOptions shaft_check;
  void Check() const;
};
PoseProtocolResult RunRenderedPoseProtocol(const RenderedPoseProtocolOptions& options);

// A Markdown table, one row per (label, result).
std::string FormatPoseProtocolTable(
    const std::vector<std::pair<std::string, PoseProtocolResult>>& rows);

}  // namespace endoscale
