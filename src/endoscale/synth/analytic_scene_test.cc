#include "endoscale/synth/analytic_scene.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "endoscale/geometry/cylinder.h"

namespace endoscale {
namespace {

TEST(AnalyticScene, ShaftDepthEqualsTheAnalyticCylinderDepth) {
  for (bool distortion : {false, true}) {
    RandomSceneOptions options;
    options.distortion = distortion;
    const AnalyticScene scene = RandomAnalyticScene(options, 42);
    RenderOptions render;
    render.render_image = false;
    const RenderedFrame frame = RenderAnalyticScene(scene, render);
    const InstrumentModel& m = scene.instruments.front();
    const CylinderAxis axis =
        CylinderAxis::Through(m.tip_cam, m.axis_direction_cam, m.shaft_radius_mm);
    int shaft_pixels = 0;
    for (int v = 0; v < frame.labels.rows; ++v) {
      for (int u = 0; u < frame.labels.cols; ++u) {
        const bool shaft =
            frame.labels.at<uint8_t>(v, u) == static_cast<uint8_t>(PartLabel::kShaft);
        const Eigen::Vector2d xy = scene.camera.PixelToNormalized({u, v});
        const auto z = CylinderSurfaceDepth(axis, xy);
        if (!shaft) continue;
        ++shaft_pixels;
        ASSERT_TRUE(z);
        EXPECT_NEAR(frame.depth_mm.at<float>(v, u), *z, 0.01);
        // Labels agree with the geometry: the hit lies on the tip's side of the shaft.
        EXPECT_GE(axis.AxialCoordinate(*z * xy.homogeneous()),
                  axis.AxialCoordinate(m.tip_cam) - 1e-6);
        EXPECT_EQ(frame.instance_ids.at<uint8_t>(v, u), 1);
      }
    }
    EXPECT_GT(shaft_pixels, 500);
  }
}

TEST(AnalyticScene, TissuePixelsHaveTheTissueDepth) {
  const AnalyticScene scene = RandomAnalyticScene({}, 7);
  RenderOptions render;
  render.render_image = false;
  const RenderedFrame frame = RenderAnalyticScene(scene, render);
  for (int v = 0; v < frame.labels.rows; v += 7) {
    for (int u = 0; u < frame.labels.cols; u += 7) {
      if (frame.labels.at<uint8_t>(v, u) != 0) continue;
      const double z = scene.tissue.Depth(scene.camera.PixelToNormalized({u, v}));
      EXPECT_NEAR(frame.depth_mm.at<float>(v, u), z, 1e-3);
      EXPECT_GT(z, scene.instruments.front().tip_cam.z());
    }
  }
}

TEST(AnalyticScene, SameSeedSameBytes) {
  RenderOptions render;
  render.supersampling = 2;
  render.noise_std = 2;
  const RenderedFrame a = RenderAnalyticScene(RandomAnalyticScene({}, 5), render);
  const RenderedFrame b = RenderAnalyticScene(RandomAnalyticScene({}, 5), render);
  EXPECT_EQ(cv::norm(a.image, b.image, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(a.depth_mm, b.depth_mm, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(a.labels, b.labels, cv::NORM_INF), 0);
  const RenderedFrame c = RenderAnalyticScene(RandomAnalyticScene({}, 6), render);
  EXPECT_GT(cv::norm(a.depth_mm, c.depth_mm, cv::NORM_INF), 0);
}

TEST(AnalyticScene, AllPartsAppear) {
  const AnalyticScene scene = RandomAnalyticScene({}, 9);
  RenderOptions render;
  render.render_image = false;
  const RenderedFrame frame = RenderAnalyticScene(scene, render);
  for (int label = 0; label <= 2; ++label)
    EXPECT_GT(cv::countNonZero(frame.labels == label), 0) << label;
}

}  // namespace
}  // namespace endoscale
