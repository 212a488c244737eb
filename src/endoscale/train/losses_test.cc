#include "endoscale/train/losses.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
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

// A rendered-like frame (1, 1, 40, 60): tissue on a slanted plane 60-90 mm away, a shaft band
// (rows 15-24, label 1) at 40-46 mm, and a map proportional to it in other units (x 3.7) with
// 1 % pixel noise (seeded), as a network's relative map is.
struct ShaftScene {
  at::Tensor gt, labels, depth;
};

ShaftScene MakeShaftScene() {
  at::manual_seed(7);
  const at::Tensor x = at::linspace(0, 1, 60).view({1, 1, 1, 60}).expand({1, 1, 40, 60});
  at::Tensor gt = (60 + 30 * x).clone();
  at::Tensor labels = at::zeros({1, 1, 40, 60}, at::kByte);
  labels.narrow(2, 15, 10).fill_(1);
  gt.narrow(2, 15, 10).copy_(40 + 6 * x.narrow(2, 15, 10));
  const at::Tensor depth = 3.7 * gt * (1 + 0.01 * at::randn({1, 1, 40, 60}));
  return {gt, labels, depth};
}

// The rows of the shaft (15-24) within `rim` rows of its edges, and the tissue rows beside it.
at::Tensor RimRows(int rim) {
  at::Tensor rows = at::zeros({1, 1, 40, 60}, at::kBool);
  for (int r : {15 - rim, 15, 25 - rim, 25}) rows.narrow(2, r, rim).fill_(true);
  return rows;
}

TEST(Losses, TheShaftTermOfAProportionalMapIsItsNoise) {
  const ShaftScene s = MakeShaftScene();
  const at::Tensor loss = ShaftToTissueLoss(s.depth, s.gt, s.labels, 150);
  ASSERT_TRUE(loss.defined());
  EXPECT_LT(loss.item<double>(), 0.003);
}

TEST(Losses, TheShaftTermIsHowFarTheShaftIsPutOffItsTissue) {
  const ShaftScene s = MakeShaftScene();
  for (const double factor : {1.08, 0.9}) {
    const at::Tensor off = at::where(s.labels == 1, s.depth * factor, s.depth);
    EXPECT_NEAR(ShaftToTissueLoss(off, s.gt, s.labels, 150).item<double>(),
                std::abs(std::log(factor)), 0.003)
        << factor;
  }
}

TEST(Losses, TheShaftTermLeavesTheSilhouettesOut) {
  // The map is wrong only within 2 px of the shaft's edges, on both sides, as a smooth map is
  // where the truth steps.
  const ShaftScene s = MakeShaftScene();
  const at::Tensor blurred_edges = at::where(RimRows(2), s.depth * 1.5, s.depth);
  EXPECT_LT(ShaftToTissueLoss(blurred_edges, s.gt, s.labels, 150).item<double>(), 0.003);
  // One more pixel is counted: its error shows.
  const at::Tensor wider = at::where(RimRows(3), s.depth * 1.5, s.depth);
  EXPECT_GT(ShaftToTissueLoss(wider, s.gt, s.labels, 150).item<double>(), 0.05);
}

TEST(Losses, TheShaftTermPullsTheShaftTowardsItsTissue) {
  const ShaftScene s = MakeShaftScene();
  const at::Tensor off = at::where(s.labels == 1, s.depth * 1.08, s.depth).requires_grad_(true);
  ShaftToTissueLoss(off, s.gt, s.labels, 150).backward();
  // The shaft is too far: nearer lowers the term, farther tissue too. The middle half of each
  // region's counted pixels (the shaft's rows 17-22, all 360 of them; the tissue's rows 0-12 and
  // 27-39) gets the gradient, none the wrong way.
  const at::Tensor shaft = off.grad().narrow(2, 17, 6), tissue = off.grad().narrow(2, 0, 13);
  EXPECT_GE(shaft.min().item<double>(), 0);
  EXPECT_LE(tissue.max().item<double>(), 0);
  EXPECT_EQ((shaft > 0).sum().item<int64_t>(), 180);
  EXPECT_NEAR((tissue < 0).sum().item<double>() / tissue.numel(), 0.5, 0.06);
}

TEST(Losses, TheShaftTermNeedsEnoughOfBothRegions) {
  const ShaftScene s = MakeShaftScene();
  const at::Tensor no_tool = at::zeros_like(s.labels);
  EXPECT_FALSE(ShaftToTissueLoss(s.depth, s.gt, no_tool, 150).defined());
  // 10 rows x 60 columns of shaft, 6 x 60 = 360 of them eroded: under 400 it is too small.
  EXPECT_TRUE(ShaftToTissueLoss(s.depth, s.gt, s.labels, 150, 360).defined());
  EXPECT_FALSE(ShaftToTissueLoss(s.depth, s.gt, s.labels, 150, 400).defined());
  // Ground truth beyond max_gt is not counted: the tissue (60-90 mm) is out at 50 mm.
  EXPECT_FALSE(ShaftToTissueLoss(s.depth, s.gt, s.labels, 50).defined());
}

TEST(Losses, ErodedMasksLoseTheirRimButNotAtTheImageBorder) {
  at::Tensor mask = at::zeros({1, 20, 20}, at::kBool);
  mask.narrow(1, 5, 10).narrow(2, 5, 10).fill_(true);
  EXPECT_EQ(ErodedMask(mask, 2).sum().item<int64_t>(), 6 * 6);
  EXPECT_TRUE(ErodedMask(mask, 0).equal(mask));
  at::Tensor corner = at::zeros({1, 20, 20}, at::kBool);
  corner.narrow(1, 0, 10).narrow(2, 0, 10).fill_(true);
  EXPECT_EQ(ErodedMask(corner, 2).sum().item<int64_t>(), 8 * 8);
}

TEST(Losses, ErodedMasksAreOpenCvsEllipticalErosion) {
  // Seeded blobs (discs and a bar, some cut by the border) eroded here and by cv::erode with the
  // element the pipeline and the validation use: the same pixels.
  cv::Mat blobs = cv::Mat::zeros(48, 64, CV_8U);
  cv::RNG rng(15);
  for (int i = 0; i < 6; ++i) {
    cv::circle(blobs, {rng.uniform(0, 64), rng.uniform(0, 48)}, rng.uniform(3, 12), 255, -1);
  }
  cv::line(blobs, {0, 40}, {63, 30}, 255, 5);
  const at::Tensor mask = at::from_blob(blobs.data, {1, 48, 64}, at::kByte).clone().gt(0);
  for (int pixels : {1, 2, 4}) {
    SCOPED_TRACE(pixels);
    cv::Mat expected;
    cv::erode(blobs, expected,
              cv::getStructuringElement(cv::MORPH_ELLIPSE, {2 * pixels + 1, 2 * pixels + 1}));
    const at::Tensor eroded = ErodedMask(mask, pixels).to(at::kByte).contiguous();
    const cv::Mat got(48, 64, CV_8U, eroded.data_ptr<uint8_t>());
    EXPECT_EQ(cv::countNonZero(got != (expected > 0) / 255), 0);
    EXPECT_GT(cv::countNonZero(expected), 0);
  }
}

TEST(Losses, ThePhotometricTermLeavesTheInstrumentsOut) {
  at::Tensor per_pixel = at::ones({2, 1, 4, 4});
  at::Tensor labels = at::zeros({2, 1, 4, 4}, at::kByte);
  labels[0].narrow(1, 0, 2).fill_(1);  // shaft
  labels[1].narrow(1, 0, 1).fill_(3);  // jaws
  per_pixel = at::where(labels > 0, at::full_like(per_pixel, 100), per_pixel);
  EXPECT_NEAR(PhotometricTerm(per_pixel, labels).item<double>(), 1, 1e-6);
  EXPECT_NEAR(PhotometricTerm(per_pixel).item<double>(), (12 * 100 + 20) / 32.0, 1e-4);
  EXPECT_EQ(PhotometricTerm(per_pixel, at::ones_like(labels)).item<double>(), 0);
}

}  // namespace
}  // namespace endoscale::train
