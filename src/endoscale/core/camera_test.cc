#include "endoscale/core/camera.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <random>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

using ::testing::HasSubstr;

CameraParams Pinhole() { return {640, 512, 520, 515, 322.5, 251.25, DistortionModel::kNone, {}}; }

TEST(Camera, ResizeScalesFocalAndCentreAboutPixelCentres) {
  const Camera camera(Pinhole());
  const Camera half = camera.Resized(320, 256);
  EXPECT_DOUBLE_EQ(half.params().fx, 260);
  EXPECT_DOUBLE_EQ(half.params().fy, 257.5);
  // c' = s (c + 1/2) - 1/2
  EXPECT_DOUBLE_EQ(half.params().cx, 0.5 * (322.5 + 0.5) - 0.5);
  EXPECT_DOUBLE_EQ(half.params().cy, 0.5 * (251.25 + 0.5) - 0.5);
  // The image's outer corner stays the outer corner: the continuous coordinate -0.5 maps to
  // -0.5 and W - 0.5 to W' - 0.5, so a ray keeps its place in the picture.
  const Eigen::Vector2d xy = camera.IdealToNormalized({639.5, 511.5});
  const Eigen::Vector2d px_half = half.NormalizedToIdeal(xy);
  EXPECT_NEAR(px_half.x(), 319.5, 1e-12);
  EXPECT_NEAR(px_half.y(), 255.5, 1e-12);
  EXPECT_THROW(camera.Resized(0, 10), InputError);
}

void ExpectRoundTrip(const CameraParams& params, double tolerance_px) {
  const Camera camera(params);
  std::vector<Eigen::Vector2d> px;
  for (int v = 0; v < params.height; v += 16) {
    for (int u = 0; u < params.width; u += 16) px.emplace_back(u + 0.25, v + 0.75);
  }
  const auto xy = camera.PixelsToNormalized(px);
  const auto back = camera.NormalizedToPixels(xy);
  double worst = 0;
  for (size_t i = 0; i < px.size(); ++i) worst = std::max(worst, (back[i] - px[i]).norm());
  EXPECT_LT(worst, tolerance_px) << ToString(params.model);
}

TEST(Camera, UndistortDistortRoundTripAcrossTheImage) {
  CameraParams strong = Pinhole();
  strong.fx = strong.fy = 450;
  strong.model = DistortionModel::kPlumbBob;
  strong.coeffs = {-0.35, 0.9 * 0.35 * 0.35, 0.001, -0.0005, 0};
  ExpectRoundTrip(strong, 1e-6);

  CameraParams rational = Pinhole();
  rational.model = DistortionModel::kPlumbBob;
  rational.coeffs = {-0.2, 0.05, 0, 0, 0.001, 0.01, 0.002, 0.0005};
  ExpectRoundTrip(rational, 1e-6);

  CameraParams fisheye = Pinhole();
  fisheye.fx = fisheye.fy = 300;
  fisheye.model = DistortionModel::kFisheye;
  fisheye.coeffs = {-0.05, 0.01, -0.002, 0.0004};
  ExpectRoundTrip(fisheye, 1e-6);
}

TEST(Camera, ProjectionMatchesPinholeWithoutDistortion) {
  const Camera camera(Pinhole());
  const Eigen::Vector2d px = camera.ProjectToPixel({10, -5, 100});
  EXPECT_NEAR(px.x(), 520 * 0.1 + 322.5, 1e-12);
  EXPECT_NEAR(px.y(), 515 * -0.05 + 251.25, 1e-12);
  EXPECT_FALSE(camera.HasDistortion());
}

TEST(Camera, ValidationNamesTheField) {
  CameraParams p = Pinhole();
  p.fx = -3;
  try {
    Camera camera(p, "camera.yaml");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(std::string(e.what()),
                HasSubstr("camera.yaml: camera_matrix: fx must be positive"));
  }
  p = Pinhole();
  p.cy = std::nan("");
  EXPECT_THROW(Camera{p}, InputError);
  p = Pinhole();
  p.model = DistortionModel::kFisheye;
  p.coeffs = {0.1, 0.2};
  EXPECT_THROW(Camera{p}, InputError);
  p = Pinhole();
  p.cx = 700;
  EXPECT_THROW(Camera{p}, InputError);
  p = Pinhole();
  p.width = 0;
  EXPECT_THROW(Camera{p}, InputError);
}

}  // namespace
}  // namespace endoscale

namespace endoscale {
namespace {

// The shared grid is PixelsToNormalized of its pixels, row by row, and copies share it.
TEST(Camera, NormalizedGridIsTheGridsPixelsUndistortedAndShared) {
  const Camera camera(CameraParams{
      64, 48, 60, 62, 31.5, 23.5, DistortionModel::kPlumbBob, {-0.3, 0.09, 0.001, -0.002, 0}});
  const std::vector<Eigen::Vector2d>& grid = camera.NormalizedGrid(5);
  std::vector<Eigen::Vector2d> px;
  for (int v = 2; v < 48; v += 5) {
    for (int u = 2; u < 64; u += 5) px.emplace_back(u, v);
  }
  const std::vector<Eigen::Vector2d> expected = camera.PixelsToNormalized(px);
  ASSERT_EQ(grid.size(), expected.size());
  for (size_t k = 0; k < grid.size(); ++k) EXPECT_EQ(grid[k], expected[k]) << k;
  const Camera copy = camera;
  EXPECT_EQ(&copy.NormalizedGrid(5), &grid);
  EXPECT_NE(&camera.NormalizedGrid(3), &grid);
}

}  // namespace
}  // namespace endoscale
