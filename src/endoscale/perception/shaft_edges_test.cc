#include "endoscale/perception/shaft_edges.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "endoscale/geometry/axis_uncertainty.h"
#include "endoscale/geometry/cylinder.h"
#include "endoscale/perception/edge_refine.h"
#include "endoscale/synth/analytic_scene.h"

namespace endoscale {
namespace {

// Largest distance, over the fitted span, between a fitted ideal-pixel line and the nearest of
// the true edge lines.
double WorstEdgeOffsetPx(const LineFit& fit, const AnalyticScene& scene) {
  const InstrumentModel& m = scene.instruments.front();
  const auto normals = *EdgeNormalsFromAxis(
      CylinderAxis::Through(m.tip_cam, m.axis_direction_cam, m.shaft_radius_mm));
  const Eigen::Matrix3d K_inv_t = scene.camera.K().inverse().transpose();
  double best = 1e300;
  for (const auto& n : normals) {
    const Line2 truth = Line2::FromHomogeneous(K_inv_t * n);
    const Eigen::Vector2d end1 = fit.centroid + 0.5 * fit.extent * fit.line.Direction();
    const Eigen::Vector2d end2 = fit.centroid - 0.5 * fit.extent * fit.line.Direction();
    best = std::min(
        best, std::max(std::abs(truth.SignedDistance(end1)), std::abs(truth.SignedDistance(end2))));
  }
  return best;
}

TEST(ShaftEdges, SubPixelEdgesFromMasksAndImages) {
  int refined_edges = 0, extracted = 0;
  for (bool distortion : {false, true}) {
    RandomSceneOptions options;
    options.distortion = distortion;
    for (uint64_t seed = 1; seed <= 3; ++seed) {
      const AnalyticScene scene = RandomAnalyticScene(options, seed);
      RenderOptions render;
      render.supersampling = 3;
      const RenderedFrame frame = RenderAnalyticScene(scene, render);
      const auto instruments = SplitInstruments(InterpretMask(frame.labels, "mask"), 100, 3);
      ASSERT_EQ(instruments.size(), 1u);
      const auto edges = ExtractShaftEdges(instruments[0], scene.camera);
      if (!edges) continue;  // refused with a reason (e.g. a steep, short shaft); counted below
      ++extracted;
      EXPECT_TRUE(edges->distal_known);
      EXPECT_FALSE(edges->rim_points_px.empty());
      cv::Mat gray8, gray;
      cv::cvtColor(frame.image, gray8, cv::COLOR_BGR2GRAY);
      gray8.convertTo(gray, CV_32F);
      for (const LineFit& fit : edges->fits) {
        // Midpoints between pixels average out to a fraction of a pixel on straight edges.
        EXPECT_LT(WorstEdgeOffsetPx(fit, scene), 0.25);
        const auto refined = RefineEdgeOnImage(gray, scene.camera, fit);
        if (!refined) continue;  // too little contrast along this edge: the mask line is kept
        ++refined_edges;
        // The renderer's Lambertian shaft darkens towards its silhouette, which pulls the image
        // edge inwards by a few tenths of a pixel (see the edge_refine.h contract).
        EXPECT_LT(WorstEdgeOffsetPx(*refined, scene), 1.5);
      }
    }
  }
  EXPECT_GE(extracted, 5);      // of 6
  EXPECT_GE(refined_edges, 8);  // of 12
}

TEST(EdgeRefine, FindsAFlatShadedStepToAHundredthOfAPixel) {
  const Camera camera(CameraParams{200, 200, 300, 300, 99.5, 99.5, DistortionModel::kNone, {}});
  for (double angle : {0.3, 0.785, 1.2}) {
    const Eigen::Vector2d n(-std::sin(angle), std::cos(angle));  // points into the dark side
    const double c = -n.dot(Eigen::Vector2d(100.3, 100.2));
    cv::Mat gray(200, 200, CV_32F);
    const int S = 16;
    for (int v = 0; v < 200; ++v) {
      for (int u = 0; u < 200; ++u) {
        double sum = 0;
        for (int j = 0; j < S; ++j) {
          for (int i = 0; i < S; ++i) {
            const Eigen::Vector2d p(u + (i + 0.5) / S - 0.5, v + (j + 0.5) / S - 0.5);
            sum += n.dot(p) + c > 0 ? 50 : 200;
          }
        }
        gray.at<float>(v, u) = static_cast<float>(sum / (S * S));
      }
    }
    std::vector<Eigen::Vector2d> pts;
    const Eigen::Vector2d dir(-n.y(), n.x()), foot = -c * n;
    for (int t = -60; t <= 60; ++t) {
      pts.push_back(foot + (t + dir.dot(Eigen::Vector2d(100, 100))) * dir + 0.4 * n);
    }
    LineFit start = *FitLineTls(pts);
    start.line = start.line.OrientedTowards(start.centroid + 3 * n);
    const auto refined = RefineEdgeOnImage(gray, camera, start);
    ASSERT_TRUE(refined);
    EXPECT_NEAR(n.dot(refined->centroid) + c, 0, 0.01) << angle;
  }
}

TEST(ShaftEdges, OnlyOneEdgeVisibleIsDegenerate) {
  // A shaft running along the top border: its upper edge is cut off by the image.
  AnalyticScene scene;
  scene.tissue.base_depth_mm = 150;
  InstrumentModel m;
  const Eigen::Vector2d xy = scene.camera.PixelToNormalized({200, 2});
  m.tip_cam = Eigen::Vector3d(xy.x(), xy.y(), 1) * 80;
  m.axis_direction_cam = Eigen::Vector3d(1, 0, -0.2).normalized();
  scene.instruments.push_back(m);
  RenderOptions render;
  render.render_image = false;
  const RenderedFrame frame = RenderAnalyticScene(scene, render);
  const auto instruments = SplitInstruments(InterpretMask(frame.labels, "mask"), 100, 3);
  ASSERT_EQ(instruments.size(), 1u);
  const auto edges = ExtractShaftEdges(instruments[0], scene.camera);
  ASSERT_FALSE(edges);
  EXPECT_EQ(edges.error().status, Status::kDegenerate);
  EXPECT_NE(edges.error().reason.find("one shaft edge"), std::string::npos) << edges.error().reason;
}

}  // namespace
}  // namespace endoscale
