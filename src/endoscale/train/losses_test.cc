#include "endoscale/train/losses.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <string>

#include "endoscale/io/npy.h"

namespace endoscale::train {
namespace {

at::Tensor Load(const std::string& name) {
  const NpyArray a = ReadNpy(std::string(ENDOSCALE_LOSSES_FIXTURE) + "/" + name + ".npy");
  return at::from_blob(const_cast<float*>(a.data.data()), a.shape, at::kFloat).clone();
}

double MaxDiff(const at::Tensor& a, const at::Tensor& b) {
  EXPECT_EQ(a.sizes(), b.sizes());
  return (a.to(at::kFloat) - b).abs().max().item<double>();
}

TEST(Losses, SsimAndPhotometricErrorMatchPyTorch) {
  const at::Tensor target = Load("target"), source = Load("source_a");
  EXPECT_LT(MaxDiff(SsimDissimilarity(source, target), Load("ssim")), 1e-5);
  EXPECT_LT(MaxDiff(PhotometricError(source, target), Load("photometric")), 1e-5);
  EXPECT_LT(PhotometricError(target, target).abs().max().item<double>(), 1e-6);  // zero on itself
}

TEST(Losses, EdgeAwareSmoothnessMatchesPyTorchAndIgnoresTheDisparityScale) {
  const at::Tensor disparity = Load("disparity"), image = Load("target");
  const at::Tensor s = EdgeAwareSmoothness(disparity, image);
  EXPECT_NEAR(s.item<double>(), Load("smoothness").item<double>(), 1e-6);
  EXPECT_NEAR(EdgeAwareSmoothness(disparity * 7, image).item<double>(), s.item<double>(), 1e-5);
  EXPECT_NEAR(EdgeAwareSmoothness(at::ones_like(disparity), image).item<double>(), 0, 1e-9);
}

TEST(Losses, PoseParametersMatchPyTorchAndInvert) {
  const at::Tensor aa = Load("axis_angle"), t = Load("translation");
  EXPECT_LT(MaxDiff(RotationFromAxisAngle(aa), Load("rotation")), 1e-6);
  const at::Tensor M = TransformFromParameters(aa, t, false);
  EXPECT_LT(MaxDiff(M, Load("transform")), 1e-6);
  EXPECT_LT(MaxDiff(TransformFromParameters(aa, t, true), Load("transform_inverse")), 1e-6);
  const at::Tensor identity = at::matmul(M, TransformFromParameters(aa, t, true));
  EXPECT_LT((identity - at::eye(4).expand_as(identity)).abs().max().item<double>(), 1e-6);
}

TEST(Losses, WarpWithAKnownPoseAndDepthMatchesPyTorch) {
  const at::Tensor warped =
      WarpToTarget(Load("source_a"), Load("depth"), Load("K"), Load("transform"));
  EXPECT_LT(MaxDiff(warped, Load("warped_a")), 1e-4);
  // With the identity pose every pixel lands on itself.
  const at::Tensor source = Load("source_a");
  const at::Tensor same =
      WarpToTarget(source, Load("depth"), Load("K"), at::eye(4).expand({2, 4, 4}));
  EXPECT_LT(MaxDiff(same, source), 1e-4);
}

// Flipping the images flips the warp, when the motion is mirrored with them and cx too.
TEST(Losses, AMirroredMotionWarpsTheFlippedImagesAsTheFlippedWarp) {
  const at::Tensor source = Load("source_a"), depth = Load("depth"), K = Load("K");
  const MotionParameters motion{Load("axis_angle"), Load("translation")};
  const at::Tensor warped = WarpToTarget(
      source, depth, K, TransformFromParameters(motion.axis_angle, motion.translation, false));
  const int64_t W = source.size(3);
  at::Tensor K_mirrored = K.clone();
  K_mirrored.select(1, 0).select(1, 2).copy_((W - 1) - K.select(1, 0).select(1, 2));
  const MotionParameters mirrored = MirroredHorizontally(motion);
  const at::Tensor warped_flipped =
      WarpToTarget(source.flip({3}), depth.flip({3}), K_mirrored,
                   TransformFromParameters(mirrored.axis_angle, mirrored.translation, false));
  EXPECT_LT(MaxDiff(warped_flipped, warped.flip({3})), 1e-4);
  // Not mirroring the motion does not give the flipped warp: the test can tell.
  const at::Tensor unmirrored =
      WarpToTarget(source.flip({3}), depth.flip({3}), K_mirrored,
                   TransformFromParameters(motion.axis_angle, motion.translation, false));
  EXPECT_GT(MaxDiff(unmirrored, warped.flip({3})), 1e-2);
}

TEST(Losses, MinimumReprojectionAndAutoMaskMatchPyTorch) {
  const at::Tensor target = Load("target"), a = Load("source_a"), b = Load("source_b");
  const at::Tensor depth = Load("depth"), K = Load("K"), pose = Load("transform");
  const MinReprojection m = MinimumReprojection(
      target, {a, b}, {WarpToTarget(a, depth, K, pose), WarpToTarget(b, depth, K, pose)}, 0.0);
  EXPECT_LT(MaxDiff(m.loss, Load("min_loss")), 1e-5);
  EXPECT_EQ(MaxDiff(m.warped_wins.to(at::kFloat), Load("warped_wins")), 0);
}

TEST(Losses, GradientThroughWarpAndSmoothnessMatchesPyTorch) {
  const at::Tensor disparity = Load("disparity").requires_grad_(true);
  const at::Tensor target = Load("target");
  const at::Tensor total =
      EdgeAwareSmoothness(disparity, target) * 1e-3 +
      PhotometricError(WarpToTarget(Load("source_a"), 1 / disparity, Load("K"), Load("transform")),
                       target)
          .mean();
  total.backward();
  EXPECT_NEAR(total.item<double>(), Load("total").item<double>(), 1e-6);
  const at::Tensor reference = Load("grad_disparity");
  EXPECT_LT(MaxDiff(disparity.grad(), reference),
            1e-4 * reference.abs().max().item<double>() + 1e-9);
}

}  // namespace
}  // namespace endoscale::train
