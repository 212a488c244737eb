#include "endoscale/pipeline/metric_depth.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>

#include "endoscale/core/errors.h"
#include "endoscale/core/statistics.h"
#include "endoscale/eval/depth_metrics.h"
#include "endoscale/synth/analytic_scene.h"

namespace endoscale {
namespace {

RenderedFrame Render(const AnalyticScene& scene) {
  RenderOptions render;
  render.render_image = false;
  return RenderAnalyticScene(scene, render);
}

// What a relative-depth network gives, up to its errors: the true depth through an unknown
// affine map, in depth or in inverse depth, plus multiplicative noise.
cv::Mat MakeRelative(const cv::Mat& depth_mm, bool inverse, double a, double b, double noise,
                     uint64_t seed) {
  cv::Mat rel(depth_mm.size(), CV_32F);
  cv::RNG rng(seed);
  for (int v = 0; v < rel.rows; ++v) {
    for (int u = 0; u < rel.cols; ++u) {
      const double z = depth_mm.at<float>(v, u);
      const double f = inverse ? 1.0 / z : z;
      rel.at<float>(v, u) = static_cast<float>((a * f + b) * (1 + rng.gaussian(noise)));
    }
  }
  return rel;
}

std::vector<float> Flat(const cv::Mat& m) {
  return std::vector<float>(m.begin<float>(), m.end<float>());
}

struct Space {
  bool inverse;
  double a, b;
};

void PrintTo(const Space& s, std::ostream* os) {
  *os << (s.inverse ? "D = " : "D = ") << s.a << (s.inverse ? " / z + " : " z + ") << s.b;
}

class MetricDepthEndToEnd : public ::testing::TestWithParam<Space> {};

TEST_P(MetricDepthEndToEnd, RecoversMetricDepthFromTrueMasksAndAffineRelativeDepth) {
  RandomSceneOptions scene_options;
  std::vector<double> abs_rel, ratio;
  for (uint64_t seed = 1; seed <= 4; ++seed) {
    const AnalyticScene scene = RandomAnalyticScene(scene_options, 1000002 + seed);
    const RenderedFrame frame = Render(scene);
    const cv::Mat relative =
        MakeRelative(frame.depth_mm, GetParam().inverse, GetParam().a, GetParam().b, 0.01, seed);
    const FrameScale fs =
        SolveFrameScale(frame.labels, cv::Mat(), relative, GetParam().inverse, scene.camera);
    ASSERT_TRUE(fs.fit) << "seed " << seed << ": " << fs.failure;
    EXPECT_GT(fs.samples.size(), 100u);
    const cv::Mat metric = ApplyScale(relative, *fs.fit, 1000);
    DepthMetricsOptions metrics;
    metrics.max_depth_mm = 1000;
    metrics.median_scaling = false;
    const auto m = ComputeDepthMetrics(Flat(metric), Flat(frame.depth_mm), metrics);
    ASSERT_TRUE(m);
    abs_rel.push_back(m->abs_rel);
    std::vector<double> gt, pred;
    for (int i = 0; i < metric.rows * metric.cols; ++i) {
      if (metric.at<float>(i) > 0) {
        gt.push_back(frame.depth_mm.at<float>(i));
        pred.push_back(metric.at<float>(i));
      }
    }
    ratio.push_back(Median(gt) / Median(pred));
  }
  for (size_t i = 0; i < abs_rel.size(); ++i) {
    EXPECT_LE(abs_rel[i], 0.03) << "scene " << i;
    EXPECT_NEAR(ratio[i], 1.0, 0.03) << "scene " << i;
  }
}

INSTANTIATE_TEST_SUITE_P(DepthAndInverseDepth, MetricDepthEndToEnd,
                         ::testing::Values(Space{false, 0.013, 0.4}, Space{true, 37.0, 0.05}),
                         [](const auto& info) { return info.param.inverse ? "inverse" : "depth"; });

TEST(MetricDepth, NoToolGivesNoScaleWithAReason) {
  AnalyticScene scene;
  const RenderedFrame frame = Render(scene);
  const FrameScale fs =
      SolveFrameScale(frame.labels, cv::Mat(), frame.depth_mm, false, scene.camera);
  EXPECT_FALSE(fs.fit);
  EXPECT_FALSE(fs.failure.empty());
}

TEST(MetricDepth, RelativeMapOfTheWrongSizeIsAnInputError) {
  const AnalyticScene scene = RandomAnalyticScene({}, 1000003);
  const RenderedFrame frame = Render(scene);
  EXPECT_THROW(
      SolveFrameScale(frame.labels, cv::Mat(), cv::Mat(100, 100, CV_32F, 1.f), false, scene.camera),
      InputError);
}

ScaleFit Fit(double eta, double gamma) {
  ScaleFit f;
  f.eta = eta;
  f.gamma = gamma;
  f.space = DepthSpace::kDepth;
  return f;
}

TEST(ScaleTracker, SmoothsCarriesAndRejectsOutliers) {
  ScaleTrackerOptions options;
  options.time_constant_frames = 2;
  ScaleTracker tracker(options);
  EXPECT_EQ(tracker.Update(std::nullopt, 0).source, ScaleSource::kNone);
  auto t = tracker.Update(Fit(0.01, 0), 1.0);
  EXPECT_EQ(t.source, ScaleSource::kThisFrame);
  EXPECT_DOUBLE_EQ(t.fit.eta, 0.01);
  // A 10 % different fit moves the scale part of the way: 1 - exp(-1/2).
  t = tracker.Update(Fit(0.011, 0), 1.0);
  EXPECT_NEAR(t.fit.eta, 0.01 + (1 - std::exp(-0.5)) * 0.001, 1e-12);
  const double filtered = t.fit.eta;
  // No instrument: carried.
  t = tracker.Update(std::nullopt, 0);
  EXPECT_EQ(t.source, ScaleSource::kCarried);
  EXPECT_DOUBLE_EQ(t.fit.eta, filtered);
  // A fit that doubles the depth is an outlier: rejected, carried.
  t = tracker.Update(Fit(0.005, 0), 1.0);
  EXPECT_TRUE(t.outlier);
  EXPECT_EQ(t.source, ScaleSource::kCarried);
  EXPECT_DOUBLE_EQ(t.fit.eta, filtered);
  // Three in a row: the scene changed, restart from the new fit.
  tracker.Update(Fit(0.005, 0), 1.0);
  t = tracker.Update(Fit(0.005, 0), 1.0);
  EXPECT_FALSE(t.outlier);
  EXPECT_DOUBLE_EQ(t.fit.eta, 0.005);
}

TEST(ScaleTracker, ResumesFromItsState) {
  ScaleTracker a;
  a.Update(Fit(0.01, 0.1), 1.0);
  a.Update(Fit(0.0102, 0.1), 1.0);
  ScaleTracker b({}, a.state());
  const auto ta = a.Update(Fit(0.0104, 0.1), 1.0);
  const auto tb = b.Update(Fit(0.0104, 0.1), 1.0);
  EXPECT_DOUBLE_EQ(ta.fit.eta, tb.fit.eta);
  EXPECT_DOUBLE_EQ(ta.fit.gamma, tb.fit.gamma);
}

TEST(ScaleTracker, ZeroTimeConstantMakesFramesIndependent) {
  ScaleTrackerOptions options;
  options.time_constant_frames = 0;
  ScaleTracker tracker(options);
  tracker.Update(Fit(0.01, 0), 1.0);
  EXPECT_DOUBLE_EQ(tracker.Update(Fit(0.02, 0), 1.0).fit.eta, 0.02);
  EXPECT_EQ(tracker.Update(std::nullopt, 0).source, ScaleSource::kNone);
}

}  // namespace
}  // namespace endoscale

namespace endoscale {
namespace {

// Several instruments contribute samples together, each weighted by its pose quality.
TEST(MetricDepth, EveryInstrumentContributesWeightedByItsQuality) {
  RandomSceneOptions options;
  options.num_instruments = 2;
  for (uint64_t seed = 1000003; seed < 1000013; ++seed) {
    const AnalyticScene scene = RandomAnalyticScene(options, seed);
    RenderOptions render;
    render.render_image = false;
    const RenderedFrame frame = RenderAnalyticScene(scene, render);
    const PoseEstimate poses = EstimateInstrumentPoses(frame.labels, scene.camera);
    int ok = 0;
    for (const auto& p : poses.instruments) ok += p.status == Status::kOk;
    if (ok < 2) continue;  // this seed's tools overlap or leave the image: try the next
    const std::vector<ScaleSample> samples = SampleShaftDepths(poses, scene.camera, frame.depth_mm);
    std::vector<double> weights;
    for (const auto& s : samples) {
      if (std::find(weights.begin(), weights.end(), s.weight) == weights.end()) {
        weights.push_back(s.weight);
      }
    }
    EXPECT_EQ(weights.size(), 2u) << "one weight per instrument";
    for (size_t i = 0; i < poses.instruments.size(); ++i) {
      const double std_deg = poses.instruments[i].uncertainty.direction_std_deg;
      const double expected = 1.0 / (1.0 + std_deg * std_deg);  // quality_deg = 1
      EXPECT_NE(std::find_if(weights.begin(), weights.end(),
                             [&](double w) { return std::abs(w - expected) < 1e-12; }),
                weights.end());
    }
    return;
  }
  FAIL() << "no seed gave two solved instruments";
}

// A fit that matches the shaft but sends the scene's median pixel to micrometres (a near-zero
// eta) or kilometres is refused with a reason; a sane one passes.
TEST(MetricDepth, ImplausibleScalesAreRefused) {
  cv::Mat relative(40, 60, CV_32F);
  for (int v = 0; v < relative.rows; ++v)
    for (int u = 0; u < relative.cols; ++u) relative.at<float>(v, u) = 0.02f + 0.0005f * u;
  ScaleFit fit;  // inverse depth: z = eta / (D - gamma); the median D is about 0.035
  fit.space = DepthSpace::kInverseDepth;
  fit.eta = 2.0;  // z(median) ~ 57 mm
  EXPECT_EQ(ImplausibleScaleReason(fit, relative, 2, 1000), "");
  fit.eta = 2e-5;  // z(median) ~ 0.6 um
  const std::string tiny = ImplausibleScaleReason(fit, relative, 2, 1000);
  EXPECT_NE(tiny.find("implausible scale"), std::string::npos) << tiny;
  fit.eta = 2e3;  // z ~ 57 m
  EXPECT_NE(ImplausibleScaleReason(fit, relative, 2, 1000), "");
  fit.eta = 2.0;
  fit.gamma = 0.1;  // beyond every value: no positive depth at the median
  EXPECT_NE(ImplausibleScaleReason(fit, relative, 2, 1000), "");
  EXPECT_EQ(ImplausibleScaleReason(fit, cv::Mat::zeros(4, 4, CV_32F), 2, 1000),
            "the relative map has no positive value");
}

}  // namespace
}  // namespace endoscale
