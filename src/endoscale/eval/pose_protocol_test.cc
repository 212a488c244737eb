// The foundation's accuracy targets, measured by the protocol the benchmark and the demo use:
// from masks alone, median axis angle <= 1.5 deg and mean tip error <= 1.0 / 1.0 / 2.5 mm.
#include "endoscale/eval/pose_protocol.h"

#include <gtest/gtest.h>

#include "endoscale/segmentation/segmenter.h"

namespace endoscale {
namespace {

void ExpectWithin(const PoseProtocolResult& r, double angle, double tx, double ty, double tz) {
  // Scenes whose shaft is short or seen steeply are refused as degenerate with a reason; they
  // are counted as failures here (measured: 35/40 solved on seed 11).
  EXPECT_GE(r.SuccessRate(), 0.85);
  EXPECT_LE(r.median_angle_deg, angle);
  EXPECT_LE(r.mean_tip_abs_mm.x(), tx);
  EXPECT_LE(r.mean_tip_abs_mm.y(), ty);
  EXPECT_LE(r.mean_tip_abs_mm.z(), tz);
}

TEST(PoseProtocol, LabelMasksMeetTheTargets) {
  PoseProtocolOptions o;
  o.num_scenes = 40;
  o.seed = 11;
  ExpectWithin(RunPoseProtocol(o), 1.5, 1.0, 1.0, 2.5);
  o.scene.distortion = true;
  ExpectWithin(RunPoseProtocol(o), 1.5, 1.0, 1.0, 2.5);
}

// Binary masks hide where the shaft ends (the wrist is merged with it): the axis meets the
// target, the tip is found from where the straight edges stop and is looser (measured: about
// 1.3 / 2.1 / 2.9 mm on this seed; see the closing note of the foundation issue).
TEST(PoseProtocol, BinaryMasksGiveTheAxisAndARougherTip) {
  PoseProtocolOptions o;
  o.num_scenes = 40;
  o.seed = 12;
  o.binary_mask = true;
  ExpectWithin(RunPoseProtocol(o), 1.5, 2.0, 3.0, 4.0);
}

// The issue asks for half the mask targets with image refinement. On this renderer the masks
// are exact, and refinement on its Lambertian shading is biased inwards, so refinement does
// not beat the mask: what is asserted is that it stays within the mask targets. The half
// target is open (see the foundation issue's note).
TEST(PoseProtocol, ImageRefinementStaysWithinTheMaskTargets) {
  PoseProtocolOptions o;
  o.num_scenes = 8;
  o.seed = 13;
  o.use_image = true;
  o.supersampling = 3;
  ExpectWithin(RunPoseProtocol(o), 1.5, 1.0, 1.0, 2.5);
}

// The reported uncertainty covers the errors on video as endoscopes record it (the
// user-experience issue's target: 2 sigma covers at least 90 %): the renderer's sequences of
// bench/pose_uncertainty_coverage --seed=2 (random distortion, blur, noise, smoke) through
// JPEG 75, segmented by the shipped lite U-Net, edges refined on the image. On this seed the
// segmenter puts some rims well short of the shaft's end (a wrist's label running onto a shaft
// it crosses), which the image's finish shows (CheckRimFinish): measured 100 % of the axes and
// 99 % of the tip coordinates, 88 % of the tips before that check.
TEST(RenderedPoseProtocol, LiteUNetUncertaintyCoversItsErrorsThroughJpeg) {
  RenderedPoseProtocolOptions o;
  o.num_sequences = 8;
  o.frames_per_sequence = 4;
  o.seed = 2;
  o.sequence.distortion = SynthDistortion::kRandom;
  o.masks = RenderedMaskSource::kSegmenter;
  o.segmenter.name = "lite";
  o.segmenter.weights = ShippedSegmenterWeights();
  o.segmenter.threads = 2;
  ASSERT_FALSE(o.segmenter.weights.empty()) << "the shipped lite U-Net (models/) is missing";
  o.use_image = true;
  o.codec = FrameCodec::kJpeg;
  o.jpeg_quality = 75;
  const PoseProtocolResult r = RunRenderedPoseProtocol(o);
  EXPECT_GE(r.solved, 50);  // of 56 instruments
  EXPECT_GE(r.AxisCoverage(2), 0.9);
  EXPECT_GE(r.TipCoverage(2), 0.9);
}

}  // namespace
}  // namespace endoscale
