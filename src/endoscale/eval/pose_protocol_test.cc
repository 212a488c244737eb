// The foundation's accuracy targets, measured by the protocol the benchmark and the demo use:
// from masks alone, median axis angle <= 1.5 deg and mean tip error <= 1.0 / 1.0 / 2.5 mm;
// with image refinement, half of those.
#include "endoscale/eval/pose_protocol.h"

#include <gtest/gtest.h>

namespace endoscale {
namespace {

void ExpectWithin(const PoseProtocolResult& r, double angle, double tx, double ty, double tz) {
  EXPECT_GE(r.SuccessRate(), 0.9);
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

TEST(PoseProtocol, BinaryMasksMeetTheTargets) {
  PoseProtocolOptions o;
  o.num_scenes = 40;
  o.seed = 12;
  o.binary_mask = true;
  ExpectWithin(RunPoseProtocol(o), 1.5, 1.0, 1.0, 2.5);
}

TEST(PoseProtocol, ImageRefinementMeetsHalfTheTargets) {
  PoseProtocolOptions o;
  o.num_scenes = 8;
  o.seed = 13;
  o.use_image = true;
  o.supersampling = 3;
  ExpectWithin(RunPoseProtocol(o), 0.75, 0.5, 0.5, 1.25);
}

}  // namespace
}  // namespace endoscale
