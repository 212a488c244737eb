#include "endoscale/run/metric_depth.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/core.hpp>
#include <random>
#include <tuple>

#include "endoscale/core/errors.h"
#include "endoscale/core/statistics.h"
#include "endoscale/metrics/depth_metrics.h"
#include "endoscale/synth/analytic_scene.h"

namespace endoscale {
namespace {

RenderedFrame Render(const AnalyticScene& scene) {
  RenderOptions render;
  render.render_image = false;
  return RenderAnalyticScene(scene, render);
}

// What a relative-depth network gives, up to its errors: the true depth through an unknown
// affine map (b = 0: proportional, as scale-consistent networks are), in depth or in inverse
// depth, with a smooth multiplicative error (a tilt of `tilt` across the image and a bump)
// and pixel noise.
cv::Mat MakeRelative(const cv::Mat& depth_mm, bool inverse, double a, double b, double tilt,
                     double noise, uint64_t seed) {
  cv::Mat rel(depth_mm.size(), CV_32F);
  cv::RNG rng(seed);
  const double phase = rng.uniform(0.0, 6.28);
  for (int v = 0; v < rel.rows; ++v) {
    for (int u = 0; u < rel.cols; ++u) {
      const double z = depth_mm.at<float>(v, u);
      const double f = inverse ? 1.0 / z : z;
      const double x = static_cast<double>(u) / rel.cols, y = static_cast<double>(v) / rel.rows;
      const double smooth = 1 + tilt * (x - 0.5) + 0.5 * tilt * std::sin(6 * y + phase);
      rel.at<float>(v, u) = static_cast<float>((a * f + b) * smooth * (1 + rng.gaussian(noise)));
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
  ScaleModel model;
};

void PrintTo(const Space& s, std::ostream* os) {
  *os << "D = " << s.a << (s.inverse ? " / z + " : " z + ") << s.b << ", " << ToString(s.model);
}

// A relative map with NaN and +-Inf pixels (a network's overflow, a map written by another
// tool with its own "unknown"): those pixels are unknown in the metric map, and the scale fit
// on the rest is the same as on a clean map, not poisoned by them. Seeded.
TEST(MetricDepth, NonFiniteRelativeValuesAreUnknownAndDoNotPoisonTheFit) {
  const AnalyticScene scene = RandomAnalyticScene({}, 1000011);
  const RenderedFrame frame = Render(scene);
  const cv::Mat clean = MakeRelative(frame.depth_mm, true, 37, 0, 0.03, 0.01, 11);
  cv::Mat dirty = clean.clone();
  cv::RNG rng(12);
  const float bad[] = {std::numeric_limits<float>::quiet_NaN(),
                       std::numeric_limits<float>::infinity(),
                       -std::numeric_limits<float>::infinity()};
  cv::Mat poisoned(clean.size(), CV_8U, cv::Scalar(0));
  for (int i = 0; i < static_cast<int>(clean.total()); ++i) {
    if (rng.uniform(0.0, 1.0) < 0.1) {  // a tenth of the pixels, shaft and tissue alike
      dirty.at<float>(i) = bad[rng.uniform(0, 3)];
      poisoned.at<uchar>(i) = 1;
    }
  }
  ASSERT_GT(cv::countNonZero(poisoned & (frame.labels == 1)), 50);  // some on the shaft
  const FrameScale on_clean =
      SolveFrameScale(frame.labels, cv::Mat(), clean, DepthSpace::kInverseDepth, scene.camera);
  const FrameScale on_dirty =
      SolveFrameScale(frame.labels, cv::Mat(), dirty, DepthSpace::kInverseDepth, scene.camera);
  ASSERT_TRUE(on_clean.fit) << on_clean.failure;
  ASSERT_TRUE(on_dirty.fit) << on_dirty.failure;
  EXPECT_TRUE(std::isfinite(on_dirty.fit->eta) && std::isfinite(on_dirty.fit->log_std));
  EXPECT_LT(on_dirty.samples.size(), on_clean.samples.size());
  // A tenth fewer samples of the same map: the same scale within its own uncertainty.
  EXPECT_NEAR(std::log(on_dirty.fit->eta / on_clean.fit->eta), 0, 2 * on_clean.fit->log_std);
  const cv::Mat metric = ApplyScale(dirty, *on_dirty.fit, 1000);
  for (int i = 0; i < static_cast<int>(metric.total()); ++i) {
    const float z = metric.at<float>(i);
    ASSERT_TRUE(std::isfinite(z)) << "pixel " << i;
    if (poisoned.at<uchar>(i)) {
      ASSERT_EQ(z, 0.0f) << "pixel " << i << " holds " << dirty.at<float>(i);
    }
  }
  EXPECT_GT(cv::countNonZero(metric > 0), static_cast<int>(0.85 * metric.total()));
}

class MetricDepthEndToEnd : public ::testing::TestWithParam<Space> {};

TEST_P(MetricDepthEndToEnd, RecoversMetricDepthFromTrueMasksAndRelativeDepth) {
  RandomSceneOptions scene_options;
  const Space& p = GetParam();
  std::vector<double> abs_rel, ratio;
  for (uint64_t seed = 1; seed <= 4; ++seed) {
    const AnalyticScene scene = RandomAnalyticScene(scene_options, 1000002 + seed);
    const RenderedFrame frame = Render(scene);
    // Proportional maps carry smooth errors as real networks do; affine ones are exact up to
    // noise (the affine fit needs the map's shift to hold over the scene).
    const double tilt = p.model == ScaleModel::kScale ? 0.03 : 0;
    const cv::Mat relative = MakeRelative(frame.depth_mm, p.inverse, p.a, p.b, tilt, 0.01, seed);
    FrameScaleOptions options;
    options.fit.model = p.model;
    const FrameScale fs = SolveFrameScale(
        frame.labels, cv::Mat(), relative,
        p.inverse ? DepthSpace::kInverseDepth : DepthSpace::kDepth, scene.camera, options);
    ASSERT_TRUE(fs.fit) << "seed " << seed << ": " << fs.failure;
    EXPECT_GT(fs.samples.size(), 100u);
    EXPECT_EQ(fs.fit->model, p.model);
    EXPECT_GT(fs.fit->log_std, 0);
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
    EXPECT_LE(abs_rel[i], 0.03 + (p.model == ScaleModel::kScale ? 0.02 : 0)) << "scene " << i;
    EXPECT_NEAR(ratio[i], 1.0, 0.03) << "scene " << i;
  }
}

INSTANTIATE_TEST_SUITE_P(ModelsAndSpaces, MetricDepthEndToEnd,
                         ::testing::Values(Space{false, 0.013, 0, ScaleModel::kScale},
                                           Space{true, 37.0, 0, ScaleModel::kScale},
                                           Space{false, 0.013, 0.4, ScaleModel::kAffine},
                                           Space{true, 37.0, 0.05, ScaleModel::kAffine}),
                         [](const auto& info) {
                           return std::string(info.param.inverse ? "inverse_" : "depth_") +
                                  std::string(ToString(info.param.model));
                         });

// What fusion does to a frame (docs/results.md, "Where the network is right on the shaft"): the
// fused map has its own units over the scene (here 0.8 x the low pass's, with its own smooth
// error) and sees the tool's pixels 15 % nearer than its scene. Fitted on the fused map, the
// scene's depth is off by the tool's bias; fitted on the low pass and carried through the
// scene, it is right. Seeded scenes, disparity and depth maps.
TEST(MetricDepth, AScaleFittedOnTheLowPassIsCarriedToTheFusedMapThroughTheScene) {
  for (const bool inverse : {true, false}) {
    for (uint64_t seed = 1; seed <= 3; ++seed) {
      const AnalyticScene scene = RandomAnalyticScene({}, 1000020 + seed);
      const RenderedFrame frame = Render(scene);
      const double a = inverse ? 37.0 : 0.013;
      const cv::Mat low = MakeRelative(frame.depth_mm, inverse, a, 0, 0.03, 0.01, seed);
      cv::Mat fused = MakeRelative(frame.depth_mm, inverse, 0.8 * a, 0, 0.03, 0.01, seed + 10);
      // Nearer: a larger disparity, a smaller depth.
      const cv::Mat tool = frame.labels > 0;
      fused.setTo(0, tool);
      cv::Mat tool_values = MakeRelative(
          frame.depth_mm, inverse, 0.8 * a * (inverse ? 1.15 : 1 / 1.15), 0, 0.03, 0.01, seed + 10);
      tool_values.copyTo(fused, tool);
      const DepthSpace space = inverse ? DepthSpace::kInverseDepth : DepthSpace::kDepth;
      const FrameScale on_low = SolveFrameScale(frame.labels, cv::Mat(), low, space, scene.camera);
      const FrameScale on_fused =
          SolveFrameScale(frame.labels, cv::Mat(), fused, space, scene.camera);
      ASSERT_TRUE(on_low.fit && on_fused.fit) << on_low.failure << on_fused.failure;
      const std::optional<ScaleFit> carried =
          TransferScaleToMap(*on_low.fit, low, fused, frame.labels);
      ASSERT_TRUE(carried);
      EXPECT_NEAR(carried->reference_ratio, 1 / 0.8, 0.03);
      EXPECT_DOUBLE_EQ(carried->log_std, on_low.fit->log_std);
      auto scene_ratio = [&](const ScaleFit& fit) {  // true over metric, median over the scene
        const cv::Mat metric = ApplyScale(fused, fit, 1000);
        std::vector<double> gt, pred;
        for (int i = 0; i < static_cast<int>(metric.total()); ++i) {
          if (tool.at<uchar>(i) == 0 && metric.at<float>(i) > 0) {
            gt.push_back(frame.depth_mm.at<float>(i));
            pred.push_back(metric.at<float>(i));
          }
        }
        return Median(gt) / Median(pred);
      };
      EXPECT_NEAR(scene_ratio(*carried), 1.0, 0.03) << "seed " << seed;
      EXPECT_GT(std::abs(scene_ratio(*on_fused.fit) - 1.0), 0.1) << "seed " << seed;
    }
  }
}

TEST(MetricDepth, AScaleCarriedToAnotherMapNeedsSceneAndMapsOfOneSize) {
  const cv::Mat low(8, 8, CV_32F, cv::Scalar(2)), fused(8, 8, CV_32F, cv::Scalar(1));
  ScaleFit fit;
  fit.eta = 10;
  fit.gamma = 0.5;
  const auto carried = TransferScaleToMap(fit, low, fused, cv::Mat::zeros(8, 8, CV_8U), 64);
  ASSERT_TRUE(carried);
  EXPECT_DOUBLE_EQ(carried->eta, 5);
  EXPECT_DOUBLE_EQ(carried->gamma, 0.25);
  EXPECT_DOUBLE_EQ(carried->reference_ratio, 2);
  // All tool: no scene to carry it through.
  EXPECT_FALSE(TransferScaleToMap(fit, low, fused, cv::Mat(8, 8, CV_8U, cv::Scalar(1)), 1));
  EXPECT_THROW(TransferScaleToMap(fit, low, cv::Mat(8, 9, CV_32F, cv::Scalar(1)),
                                  cv::Mat::zeros(8, 8, CV_8U)),
               InputError);
}

// Samples that disagree (a broken map: 40 % noise on every pixel) give a wide log_std, and the
// fit is refused as uncertain; the same map with 1 % noise is kept.
TEST(MetricDepth, UncertainScalesAreRefused) {
  const AnalyticScene scene = RandomAnalyticScene({}, 1000004);
  const RenderedFrame frame = Render(scene);
  const auto solve = [&](double noise) {
    return SolveFrameScale(frame.labels, cv::Mat(),
                           MakeRelative(frame.depth_mm, true, 37, 0, 0.03, noise, 3),
                           DepthSpace::kInverseDepth, scene.camera);
  };
  const FrameScale good = solve(0.01);
  ASSERT_TRUE(good.fit) << good.failure;
  EXPECT_LT(good.fit->log_std, 0.05);
  const FrameScale bad = solve(0.4);
  EXPECT_FALSE(bad.fit);
  EXPECT_NE(bad.failure.find("uncertain scale"), std::string::npos) << bad.failure;
}

TEST(MetricDepth, NoToolGivesNoScaleWithAReason) {
  AnalyticScene scene;
  const RenderedFrame frame = Render(scene);
  const FrameScale fs =
      SolveFrameScale(frame.labels, cv::Mat(), frame.depth_mm, DepthSpace::kDepth, scene.camera);
  EXPECT_FALSE(fs.fit);
  EXPECT_FALSE(fs.failure.empty());
}

TEST(MetricDepth, RelativeMapOfTheWrongSizeIsAnInputError) {
  const AnalyticScene scene = RandomAnalyticScene({}, 1000003);
  const RenderedFrame frame = Render(scene);
  EXPECT_THROW(SolveFrameScale(frame.labels, cv::Mat(), cv::Mat(100, 100, CV_32F, 1.f),
                               DepthSpace::kDepth, scene.camera),
               InputError);
}

ScaleFit Fit(double eta, double log_std) {
  ScaleFit f;
  f.eta = eta;
  f.log_std = log_std;
  f.space = DepthSpace::kInverseDepth;
  return f;
}

// The filter alone: without the map's own error, which only the reported log_std adds.
ScaleTrackerOptions Filtering(double time_constant) {
  ScaleTrackerOptions options;
  options.time_constant_frames = time_constant;
  options.map_log_std = 0;
  return options;
}

// The map's own error is added to what is reported, this frame's and carried, and to nothing
// the filter uses: the same scales, state and outlier decisions with it as without.
TEST(ScaleTracker, MapErrorWidensTheReportedScaleOnly) {
  ScaleTrackerOptions with_map = Filtering(5);
  with_map.map_log_std = 0.1;
  ScaleTracker plain(Filtering(5)), widened(with_map);
  const std::vector<std::optional<ScaleFit>> frames = {Fit(2.0, 0.02), Fit(2.1, 0.03), std::nullopt,
                                                       Fit(3.0, 0.02), Fit(2.05, 0.01)};
  for (const auto& frame : frames) {
    const TrackedScale a = plain.Update(frame), b = widened.Update(frame);
    ASSERT_EQ(a.source, b.source);
    EXPECT_EQ(a.outlier, b.outlier);
    EXPECT_DOUBLE_EQ(a.fit.eta, b.fit.eta);
    EXPECT_DOUBLE_EQ(b.fit.log_std, std::hypot(a.fit.log_std, 0.1));
    EXPECT_DOUBLE_EQ(plain.state().variance, widened.state().variance);
  }
  with_map.map_log_std = -0.1;
  EXPECT_THROW(with_map.Check(), InputError);
}

// Seed 3's sequence 2 (docs/results.md): a wrong first fit held the filter, and the right fits
// that followed were rejected as outliers while the record said 10 %. An outlier's frame now
// reports the rejected fit as a second place the scale may be; the filter and the next frames
// are as before.
TEST(ScaleTracker, AnOutliersFrameReportsTheScaleInDoubt) {
  ScaleTracker tracker(Filtering(5)), reference(Filtering(5));
  for (ScaleTracker* t : {&tracker, &reference}) t->Update(Fit(70.0, 0.02));
  const TrackedScale rejected = tracker.Update(Fit(26.0, 0.02));
  ASSERT_TRUE(rejected.outlier);
  EXPECT_EQ(rejected.source, ScaleSource::kCarried);
  EXPECT_DOUBLE_EQ(rejected.fit.eta, 70.0);
  const double d = std::log(70.0 / 26.0);
  EXPECT_GE(rejected.fit.log_std, d / std::sqrt(2.0));
  EXPECT_LE(rejected.fit.log_std, d / std::sqrt(2.0) + 0.05);  // and no more than the two places
  // The filter is as if the frame had no fit: the next frame reports what it would have.
  reference.Update(std::nullopt);
  const TrackedScale next = tracker.Update(std::nullopt);
  EXPECT_DOUBLE_EQ(next.fit.log_std, reference.Update(std::nullopt).fit.log_std);
  EXPECT_DOUBLE_EQ(tracker.state().variance, reference.state().variance);
}

TEST(ScaleTracker, FirstFitStartsTheFilterAndNoFitBeforeItGivesNoScale) {
  ScaleTracker tracker(Filtering(5));
  EXPECT_EQ(tracker.Update(std::nullopt).source, ScaleSource::kNone);
  const TrackedScale t = tracker.Update(Fit(2.0, 0.05));
  EXPECT_EQ(t.source, ScaleSource::kThisFrame);
  EXPECT_DOUBLE_EQ(t.fit.eta, 2.0);
  EXPECT_DOUBLE_EQ(t.fit.log_std, 0.05);
  EXPECT_DOUBLE_EQ(tracker.state().variance, 0.05 * 0.05);
}

// The Kalman gain P- / (P- + R): a confident frame moves the scale more than a doubtful one.
TEST(ScaleTracker, ConfidentFramesMoveTheScaleMoreThanDoubtfulOnes) {
  const auto moved_by = [](double log_std) {
    ScaleTracker tracker(Filtering(5));
    tracker.Update(Fit(2.0, 0.03));
    return std::log(tracker.Update(Fit(2.1, log_std)).fit.eta / 2.0);
  };
  const double confident = moved_by(0.01), doubtful = moved_by(0.04);
  EXPECT_GT(confident, 0);
  EXPECT_GT(doubtful, 0);
  EXPECT_GT(confident, 2 * doubtful);
  // Exactly the scalar Kalman update in log(eta).
  const ScaleTrackerOptions options = Filtering(5);
  const double p_minus = 0.03 * 0.03 + options.ProcessVariance();
  const double gain = p_minus / (p_minus + 0.01 * 0.01);
  EXPECT_NEAR(confident, gain * std::log(2.1 / 2.0), 1e-12);
}

// With frames of the nominal uncertainty, the settled filter's gain is 1 - exp(-1/T).
TEST(ScaleTracker, TimeConstantSetsTheSteadyStateGain) {
  const ScaleTrackerOptions options = Filtering(4);
  ScaleTracker tracker(options);
  for (int i = 0; i < 200; ++i) tracker.Update(Fit(2.0, options.nominal_log_std));
  const double before = tracker.state().log_eta;
  const TrackedScale t = tracker.Update(Fit(2.0 * std::exp(0.01), options.nominal_log_std));
  EXPECT_NEAR((std::log(t.fit.eta) - before) / 0.01, 1 - std::exp(-1 / 4.0), 1e-6);
}

TEST(ScaleTracker, CarriedFramesKeepTheScaleAndGrowItsUncertainty) {
  const ScaleTrackerOptions options = Filtering(5);
  ScaleTracker tracker(options);
  tracker.Update(Fit(2.0, 0.02));
  double last_std = 0.02;
  for (int i = 1; i <= 5; ++i) {
    const TrackedScale t = tracker.Update(std::nullopt);
    EXPECT_EQ(t.source, ScaleSource::kCarried);
    EXPECT_DOUBLE_EQ(t.fit.eta, 2.0);
    EXPECT_GT(t.fit.log_std, last_std);
    EXPECT_NEAR(t.fit.log_std * t.fit.log_std, 0.02 * 0.02 + i * options.ProcessVariance(), 1e-15);
    EXPECT_EQ(tracker.state().carried_frames, i);
    last_std = t.fit.log_std;
  }
  EXPECT_EQ(tracker.Update(Fit(2.0, 0.02)).source, ScaleSource::kThisFrame);
  EXPECT_EQ(tracker.state().carried_frames, 0);
}

// The outlier test is in standard deviations: the same 15 % jump is rejected when both sides
// are sure, accepted when the frame says it is doubtful.
TEST(ScaleTracker, OutlierTestUsesTheUncertaintyAndRestartsAfterARun) {
  ScaleTracker sure(Filtering(5));
  sure.Update(Fit(2.0, 0.01));
  TrackedScale t = sure.Update(Fit(2.3, 0.01));
  EXPECT_TRUE(t.outlier);
  EXPECT_EQ(t.source, ScaleSource::kCarried);
  EXPECT_DOUBLE_EQ(t.fit.eta, 2.0);
  EXPECT_GT(t.innovation_sigmas, 3);
  // Three in a row: the scene changed, restart from the new fit.
  sure.Update(Fit(2.3, 0.01));
  t = sure.Update(Fit(2.3, 0.01));
  EXPECT_FALSE(t.outlier);
  EXPECT_EQ(t.source, ScaleSource::kThisFrame);
  EXPECT_DOUBLE_EQ(t.fit.eta, 2.3);

  ScaleTracker doubtful(Filtering(5));
  doubtful.Update(Fit(2.0, 0.01));
  t = doubtful.Update(Fit(2.3, 0.08));
  EXPECT_FALSE(t.outlier);
  EXPECT_GT(t.fit.eta, 2.0);
  EXPECT_LT(t.fit.eta, 2.05);  // and it moves the scale little
}

// On a sequence of noisy per-frame fits of one true scale, the filtered scale is closer to the
// truth than the frames are.
TEST(ScaleTracker, FilteringBeatsTheFramesOwnScales) {
  std::mt19937_64 rng(13);
  std::normal_distribution<double> noise(0, 0.04);
  ScaleTracker tracker(Filtering(5));
  double frame_err = 0, filtered_err = 0;
  for (int i = 0; i < 60; ++i) {
    const double y = std::log(3.0) + noise(rng);
    const TrackedScale t = tracker.Update(Fit(std::exp(y), 0.04));
    if (i < 10) continue;  // settling
    frame_err += std::abs(y - std::log(3.0));
    filtered_err += std::abs(std::log(t.fit.eta / 3.0));
  }
  EXPECT_LT(filtered_err, 0.6 * frame_err);
}

TEST(ScaleTracker, ResumesFromItsStateExactly) {
  ScaleTracker a(Filtering(5));
  a.Update(Fit(0.01, 0.02));
  a.Update(Fit(0.0102, 0.03));
  a.Update(std::nullopt);
  ScaleTracker b(Filtering(5), a.state());
  for (const auto& fit : {std::optional<ScaleFit>(Fit(0.0104, 0.02)), std::optional<ScaleFit>(),
                          std::optional<ScaleFit>(Fit(0.0099, 0.05))}) {
    const auto ta = a.Update(fit);
    const auto tb = b.Update(fit);
    EXPECT_EQ(ta.fit.eta, tb.fit.eta);
    EXPECT_EQ(ta.fit.log_std, tb.fit.log_std);
    EXPECT_EQ(ta.source, tb.source);
  }
}

TEST(ScaleTracker, ZeroTimeConstantMakesFramesIndependent) {
  ScaleTracker tracker(Filtering(0));
  tracker.Update(Fit(0.01, 0.02));
  EXPECT_DOUBLE_EQ(tracker.Update(Fit(0.02, 0.02)).fit.eta, 0.02);
  EXPECT_EQ(tracker.Update(std::nullopt).source, ScaleSource::kNone);
}

TEST(ScaleTracker, OptionsValidateThemselves) {
  EXPECT_THROW(ScaleTracker(Filtering(-1)), InputError);
  ScaleTrackerOptions options;
  options.nominal_log_std = 0;
  EXPECT_THROW(options.Check(), InputError);
  options = {};
  options.outlier_sigmas = 0;
  EXPECT_THROW(options.Check(), InputError);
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

// The poses' share of the scale's uncertainty, on hand-built poses whose answer is known: an
// axis across the view at 60 mm, uncertain across itself by 0.6 mm, gives 0.6 / 60 in log
// depth; a shift along the axis moves no depth; a direction error pivots about the covariance's
// point, so it counts by how far the samples lie from it; two such instruments halve the variance.
TEST(MetricDepth, PoseUncertaintyGivesTheScalesShareAlongTheLineOfSight) {
  InstrumentPose across;
  across.status = Status::kOk;
  across.axis.point = Eigen::Vector3d(0, 0, 60);
  across.axis.direction = Eigen::Vector3d(1, 0, 0);
  PoseEstimate poses;
  poses.instruments = {across};
  poses.instruments[0].uncertainty.covariance.block<3, 3>(3, 3) =
      0.36 * Eigen::Matrix3d::Identity();
  std::vector<ScaleSample> at_point(10, ScaleSample{1.0, 60.0, 1.0, 0, 0, 0.0});
  EXPECT_NEAR(PoseLogScaleStd(poses, at_point), 0.6 / 60, 1e-12);

  poses.instruments[0].uncertainty.covariance.setZero();
  poses.instruments[0].uncertainty.covariance.block<3, 3>(3, 3) =
      100 * across.axis.direction * across.axis.direction.transpose();
  EXPECT_NEAR(PoseLogScaleStd(poses, at_point), 0, 1e-12) << "a shift along the axis";

  // 0.01 rad of direction error towards the camera, samples 20 mm from the point: the axis
  // there moves 0.2 mm along z; seen along the ray to (20, 0, 60) that is 0.2 * 60 / |p|.
  poses.instruments[0].uncertainty.covariance.setZero();
  poses.instruments[0].uncertainty.covariance(2, 2) = 1e-4;
  std::vector<ScaleSample> along(10, ScaleSample{1.0, 60.0, 1.0, 0, 0, 20.0});
  const double distance = std::hypot(20.0, 60.0);
  EXPECT_NEAR(PoseLogScaleStd(poses, along), 0.2 * 60 / (distance * distance), 1e-9);
  EXPECT_NEAR(PoseLogScaleStd(poses, at_point), 0, 1e-12) << "samples at the pivot";
  poses.instruments[0].uncertainty_axial_mm = 20;  // the covariance given at the samples' place
  EXPECT_NEAR(PoseLogScaleStd(poses, along), 0, 1e-12);

  // Two independent instruments with equal weight: sigma / sqrt(2).
  poses.instruments = {across, across};
  for (InstrumentPose& p : poses.instruments) {
    p.uncertainty.covariance.block<3, 3>(3, 3) = 0.36 * Eigen::Matrix3d::Identity();
  }
  std::vector<ScaleSample> both = at_point;
  for (ScaleSample s : at_point) {
    s.instrument = 1;
    s.group = 1;
    both.push_back(s);
  }
  EXPECT_NEAR(PoseLogScaleStd(poses, both), 0.01 / std::sqrt(2.0), 1e-12);
  EXPECT_EQ(PoseLogScaleStd(poses, {}), 0);
}

// A frame's scale carries its poses' share: log_std^2 is the samples' share^2 plus
// pose_log_std^2, the latter positive for a solved pose.
TEST(MetricDepth, AFramesScaleIncludesItsPosesUncertainty) {
  const AnalyticScene scene = RandomAnalyticScene({}, 1000003);
  const RenderedFrame frame = Render(scene);
  const cv::Mat relative = MakeRelative(frame.depth_mm, true, 50, 0, 0.03, 0.01, 7);
  const FrameScale with = SolveFrameScale(frame.labels, cv::Mat(), relative,
                                          DepthSpace::kInverseDepth, scene.camera, {});
  ASSERT_TRUE(with.fit) << with.failure;
  EXPECT_GT(with.fit->pose_log_std, 0);
  EXPECT_NEAR(with.fit->pose_log_std, PoseLogScaleStd(with.poses, with.samples), 1e-15);
  ScaleFitOptions fit_options;
  fit_options.space = DepthSpace::kInverseDepth;
  const auto samples_only = FitScale(with.samples, fit_options);
  ASSERT_TRUE(samples_only);
  EXPECT_NEAR(with.fit->log_std * with.fit->log_std,
              samples_only->log_std * samples_only->log_std +
                  with.fit->pose_log_std * with.fit->pose_log_std,
              1e-12);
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

// The pose of `pose` tilted by `deg` about its tip, in the plane of the axis and the tip's ray
// (the tilt a wrong mask gives: the far end of the shaft too near or too far).
void TiltAboutTip(InstrumentPose& pose, double deg) {
  const Eigen::Vector3d tip = *pose.tip_cam;
  const Eigen::Vector3d old_dir = pose.axis.direction;
  const double end_offset = *pose.cylinder_end_axial_mm - pose.axis.AxialCoordinate(tip);
  const Eigen::Vector3d n = old_dir.cross(tip.normalized()).normalized();
  const Eigen::Vector3d dir = Eigen::AngleAxisd(deg * M_PI / 180, n) * old_dir;
  pose.axis = CylinderAxis::Through(tip, dir, pose.axis.radius_mm);
  pose.cylinder_end_axial_mm = pose.axis.AxialCoordinate(tip) + end_offset;
}

// The network's relative map (true inverse depth with smooth errors and noise) agrees with a
// right pose along its shaft, and contradicts the same pose tilted by 40 deg about its tip: that
// instrument is refused (inconsistent) and its samples leave the fit. Seeded scenes. (A tilt of
// 15 deg changes the comparison by only 0.04-0.13 on these shafts, within what the network's
// error gives a good pose: the check is for gross errors.)
TEST(MetricDepth, PosesTheDepthNetworkContradictsAreRefused) {
  int tested = 0, refused = 0;
  for (uint64_t seed = 1000020; seed < 1000040 && tested < 4; ++seed) {
    const AnalyticScene scene = RandomAnalyticScene({}, seed);
    const RenderedFrame frame = Render(scene);
    const cv::Mat relative = MakeRelative(frame.depth_mm, true, 37, 0, 0.03, 0.02, seed);
    PoseEstimate poses = EstimateInstrumentPoses(frame.labels, scene.camera);
    if (poses.status != Status::kOk || !poses.instruments[0].tip_cam) continue;
    std::vector<ScaleSample> samples = SampleShaftDepths(poses, scene.camera, relative);
    if (samples.size() < 100) continue;  // a shaft too short to compare
    ++tested;
    PoseEstimate right = poses;
    std::vector<ScaleSample> right_samples = samples;
    RefuseInconsistentShafts(right, right_samples, DepthSpace::kInverseDepth);
    ASSERT_EQ(right.instruments[0].status, Status::kOk) << right.instruments[0].reason;
    ASSERT_TRUE(right.instruments[0].shaft_depth_disagreement);
    EXPECT_LT(std::abs(*right.instruments[0].shaft_depth_disagreement), 0.05) << "seed " << seed;
    EXPECT_EQ(right_samples.size(), samples.size());

    for (double deg : {-40.0, 40.0}) {
      PoseEstimate tilted = poses;
      TiltAboutTip(tilted.instruments[0], deg);
      std::vector<ScaleSample> tilted_samples = SampleShaftDepths(tilted, scene.camera, relative);
      ShaftDepthCheckOptions off;
      off.max_log_disagreement = 0;  // measured, not refused
      PoseEstimate kept = tilted;
      std::vector<ScaleSample> kept_samples = tilted_samples;
      RefuseInconsistentShafts(kept, kept_samples, DepthSpace::kInverseDepth, off);
      EXPECT_EQ(kept.instruments[0].status, Status::kOk);
      ASSERT_TRUE(kept.instruments[0].shaft_depth_disagreement);
      const double disagreement = *kept.instruments[0].shaft_depth_disagreement;

      RefuseInconsistentShafts(tilted, tilted_samples, DepthSpace::kInverseDepth);
      if (disagreement >= -ShaftDepthCheckOptions{}.max_log_disagreement) {
        // Tilted towards the camera the far half comes nearer than the map sees; not refused.
        EXPECT_EQ(tilted.instruments[0].status, Status::kOk);
        continue;
      }
      EXPECT_EQ(tilted.instruments[0].status, Status::kInconsistent) << "seed " << seed;
      EXPECT_NE(tilted.instruments[0].reason.find("depth network contradicts"), std::string::npos);
      EXPECT_EQ(tilted.status, Status::kInconsistent);  // the only instrument
      for (const ScaleSample& s : tilted_samples) EXPECT_NE(s.instrument, 0);
      ++refused;
    }
  }
  EXPECT_EQ(tested, 4);
  EXPECT_GE(refused, 6) << "of 8 tilted poses";
}

// Samples along one solved shaft whose pose recedes by `pose_change` and whose map by
// `network_change` (log depth, tip to far end), D proportional to 1 / z.
std::vector<ScaleSample> ShaftSamples(double pose_change, double network_change) {
  std::vector<ScaleSample> samples;
  for (int k = 0; k < 100; ++k) {
    const double t = k / 99.0;
    const double z_pose = 50 * std::exp(pose_change * t);
    samples.push_back({7.0 / (50 * std::exp(network_change * t)), z_pose, 1, 0, 0});
  }
  return samples;
}

// The check is one-sided: a pose whose shaft recedes much more than the map sees is refused; one
// that recedes less is kept (the network sees good shafts recede more than they do as often as
// less: the errors' sign is docs/results.md's). 0 measures without refusing.
TEST(MetricDepth, ShaftCheckRefusesOnlyPosesThatRecedeMoreThanTheMapSees) {
  PoseEstimate poses;
  poses.status = Status::kOk;
  poses.instruments.resize(1);
  for (const auto& [pose_change, network_change, refused] :
       {std::tuple{0.6, 0.1, true}, {0.1, 0.6, false}, {0.3, 0.25, false}}) {
    PoseEstimate p = poses;
    std::vector<ScaleSample> samples = ShaftSamples(pose_change, network_change);
    RefuseInconsistentShafts(p, samples, DepthSpace::kInverseDepth);
    ASSERT_TRUE(p.instruments[0].shaft_depth_disagreement);
    // Halves' medians at a quarter and three quarters of the shaft: half the change.
    EXPECT_NEAR(*p.instruments[0].shaft_depth_disagreement, (network_change - pose_change) / 2,
                0.01);
    EXPECT_EQ(p.instruments[0].status, refused ? Status::kInconsistent : Status::kOk);
    EXPECT_EQ(p.status, refused ? Status::kInconsistent : Status::kOk);
    EXPECT_EQ(samples.empty(), refused);
    ShaftDepthCheckOptions off;
    off.max_log_disagreement = 0;
    PoseEstimate measured = poses;
    samples = ShaftSamples(pose_change, network_change);
    RefuseInconsistentShafts(measured, samples, DepthSpace::kInverseDepth, off);
    EXPECT_EQ(measured.instruments[0].status, Status::kOk);
    EXPECT_EQ(samples.size(), 100u);
  }
}

TEST(MetricDepth, ShaftCheckOptionsValidateThemselves) {
  ShaftDepthCheckOptions o;
  o.max_log_disagreement = -0.1;
  EXPECT_THROW(o.Check(), OptionError);
  o.max_log_disagreement = std::numeric_limits<double>::infinity();
  EXPECT_THROW(o.Check(), OptionError);
  o.max_log_disagreement = 0;
  EXPECT_NO_THROW(o.Check());
}

}  // namespace
}  // namespace endoscale
