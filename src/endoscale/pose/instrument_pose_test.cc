#include "endoscale/pose/instrument_pose.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "endoscale/core/errors.h"
#include "endoscale/metrics/pose_errors.h"
#include "endoscale/pose/pose_record.h"
#include "endoscale/pose/silhouette_check.h"
#include "endoscale/synth/analytic_scene.h"

namespace endoscale {
namespace {

constexpr double kPiForTests = 3.14159265358979323846;

RenderedFrame Render(const AnalyticScene& scene) {
  RenderOptions render;
  render.render_image = false;
  return RenderAnalyticScene(scene, render);
}

AnalyticScene OneTool(const Eigen::Vector3d& tip, const Eigen::Vector3d& direction) {
  AnalyticScene scene;
  scene.tissue.base_depth_mm = tip.z() + 40;
  InstrumentModel m;
  m.tip_cam = tip;
  m.axis_direction_cam = direction.normalized();
  scene.instruments.push_back(m);
  return scene;
}

// Every number in a record is finite: failures are reasons, never NaN.
void ExpectFiniteNumbers(const nlohmann::json& j) {
  if (j.is_number()) {
    EXPECT_TRUE(std::isfinite(j.get<double>())) << j;
  }
  if (j.is_structured()) {
    for (const auto& item : j) ExpectFiniteNumbers(item);
  }
}

// The reported uncertainty adds to the edges' scatter what masks really have: correlated
// boundary errors (wider than the independent-pixel figure) and the tip's position along the
// axis (tip_sigma px of the projected axis). Without those terms it is the scatter's.
TEST(InstrumentPose, ReportedUncertaintyAddsCorrelatedEdgesAndTheTipAlongTheAxis) {
  const RenderedFrame frame = Render(OneTool({8, 4, 70}, {1, 0.3, 0.6}));
  const AnalyticScene scene = OneTool({8, 4, 70}, {1, 0.3, 0.6});
  InstrumentPoseOptions scatter_only;
  scatter_only.uncertainty.edge_correlation_px = 1e-9;  // n_eff = n
  scatter_only.uncertainty.min_edge_sigma_px = 0;
  scatter_only.uncertainty.tip_sigma_rim_px = 0;
  const PoseEstimate plain = EstimateInstrumentPoses(frame.labels, scene.camera, {}, scatter_only);
  const PoseEstimate reported = EstimateInstrumentPoses(frame.labels, scene.camera);
  ASSERT_EQ(plain.instruments.size(), 1u);
  ASSERT_EQ(reported.instruments.size(), 1u);
  const InstrumentPose& a = plain.instruments[0];
  const InstrumentPose& b = reported.instruments[0];
  ASSERT_EQ(b.status, Status::kOk) << b.reason;
  ASSERT_EQ(b.tip_source, TipSource::kRim);
  EXPECT_GT(b.uncertainty.direction_std_deg, 1.5 * a.uncertainty.direction_std_deg);
  // Along the axis, the tip's variance holds at least (tip_sigma / (px per mm))^2.
  const Eigen::Vector3d dir = b.axis.direction;
  const double px_per_mm = (scene.camera.ProjectToPixel(*b.tip_cam + 0.5 * dir) -
                            scene.camera.ProjectToPixel(*b.tip_cam - 0.5 * dir))
                               .norm();
  const double along = dir.dot(b.uncertainty.covariance.bottomRightCorner<3, 3>() * dir);
  EXPECT_GE(along, std::pow(InstrumentPoseOptions().uncertainty.tip_sigma_rim_px / px_per_mm, 2));
  EXPECT_GT(b.uncertainty.point_std_mm.norm(), a.uncertainty.point_std_mm.norm());
  // The same pose: only what is reported about it changed.
  EXPECT_LT((*a.tip_cam - *b.tip_cam).norm(), 1e-9);
  PoseUncertaintyOptions bad;
  bad.edge_correlation_px = 0;
  EXPECT_THROW(bad.Check(), InputError);
}

TEST(InstrumentPose, NoToolGivesNoToolWithAReason) {
  AnalyticScene scene;
  const PoseEstimate e = EstimateInstrumentPoses(Render(scene).labels, scene.camera);
  EXPECT_EQ(e.status, Status::kNoTool);
  EXPECT_FALSE(e.reason.empty());
  EXPECT_EQ(ToJson(PoseFrameRecord("f.png", e, {}))["status"], "no_tool");
}

TEST(InstrumentPose, ToolPointingAtTheCameraIsDegenerate) {
  const AnalyticScene scene = OneTool({5, 3, 70}, {0.05, 0.02, -1});
  const PoseEstimate e = EstimateInstrumentPoses(Render(scene).labels, scene.camera);
  EXPECT_NE(e.status, Status::kOk);
  for (const auto& p : e.instruments) EXPECT_FALSE(p.reason.empty());
  ExpectFiniteNumbers(ToJson(PoseFrameRecord("f.png", e, {})));
}

TEST(InstrumentPose, FarToolIsRefusedOrUncertainNeverNaN) {
  // 1.5 m away the shaft is a few pixels wide.
  const AnalyticScene scene = OneTool({0, 0, 1500}, {1, 0.1, -0.3});
  const PoseEstimate e = EstimateInstrumentPoses(Render(scene).labels, scene.camera);
  if (e.status == Status::kOk) {
    EXPECT_GT(e.instruments[0].uncertainty.point_std_mm.z(), 10);
  } else {
    EXPECT_FALSE(e.reason.empty());
  }
  ExpectFiniteNumbers(ToJson(PoseFrameRecord("f.png", e, {})));
}

TEST(InstrumentPose, TipOutOfViewKeepsTheAxisWithoutATip) {
  // The tip lies outside the image to the left; the shaft crosses the image.
  const AnalyticScene scene = OneTool({-80, 5, 70}, {1, 0.05, -0.3});
  const PoseEstimate e = EstimateInstrumentPoses(Render(scene).labels, scene.camera);
  ASSERT_EQ(e.status, Status::kOk) << e.reason;
  const InstrumentPose& p = e.instruments[0];
  EXPECT_FALSE(p.tip_cam.has_value());
  EXPECT_LT(AngleBetweenDeg(p.axis.direction.cwiseAbs(),
                            Eigen::Vector3d(1, 0.05, -0.3).normalized().cwiseAbs()),
            1.0);
  EXPECT_TRUE(ToJson(PoseFrameRecord("f.png", e, {}))["instruments"][0]["tip_mm"].is_null());
}

TEST(InstrumentPose, TwoInstrumentsAreSolvedSeparately) {
  // One tool from the left border, one from the right, apart. (Tools that cross merge into one
  // component of the mask: splitting those is the perception issue's instance work.)
  AnalyticScene scene;
  scene.tissue.base_depth_mm = 140;
  InstrumentModel left, right;
  left.tip_cam = {-12, -8, 75};
  left.axis_direction_cam = Eigen::Vector3d(-1, -0.2, -0.4).normalized();
  right.tip_cam = {14, 10, 85};
  right.axis_direction_cam = Eigen::Vector3d(1, 0.3, -0.5).normalized();
  scene.instruments = {left, right};
  const PoseEstimate e = EstimateInstrumentPoses(Render(scene).labels, scene.camera);
  ASSERT_EQ(e.status, Status::kOk) << e.reason;
  ASSERT_EQ(e.instruments.size(), 2u);
  for (const auto& truth : scene.instruments) {
    int matched = 0;
    for (const auto& p : e.instruments) {
      if (p.tip_cam && (*p.tip_cam - truth.tip_cam).norm() < 1.5 &&
          AngleBetweenDeg(p.axis.direction, truth.axis_direction_cam) < 1) {
        ++matched;
      }
    }
    EXPECT_EQ(matched, 1);
  }
}

TEST(InstrumentPose, DirectionPointsFromTheTipBackAlongTheShaft) {
  int solved = 0;
  for (uint64_t seed = 1; seed <= 10; ++seed) {
    const AnalyticScene scene = RandomAnalyticScene({}, seed);
    const RenderedFrame frame = Render(scene);
    for (const cv::Mat& mask : {frame.labels, cv::Mat((frame.labels > 0) / 255)}) {
      const PoseEstimate e = EstimateInstrumentPoses(mask, scene.camera);
      if (e.status != Status::kOk) continue;
      ++solved;
      EXPECT_LT(
          AngleBetweenDeg(e.instruments[0].axis.direction, scene.instruments[0].axis_direction_cam),
          5);
    }
  }
  EXPECT_GE(solved, 18);  // of 20
}

TEST(InstrumentPose, BadInputThrowsWithTheProblem) {
  const AnalyticScene scene = RandomAnalyticScene({}, 1);
  const cv::Mat small = cv::Mat::zeros(100, 100, CV_8U);
  EXPECT_THROW(EstimateInstrumentPoses(small, scene.camera), InputError);
  InstrumentPoseOptions options;
  options.radius_mm = -1;
  EXPECT_THROW(EstimateInstrumentPoses(Render(scene).labels, scene.camera, cv::Mat(), options),
               InputError);
}

TEST(InstrumentPose, RecordHasTheDesignKeys) {
  const AnalyticScene scene = RandomAnalyticScene({}, 4);
  const PoseEstimate e = EstimateInstrumentPoses(Render(scene).labels, scene.camera);
  const nlohmann::json j = ToJson(PoseFrameRecord("000004.png", e, {{"pose", 1.0}}));
  for (const char* key : {"frame", "status", "reason", "instruments", "timings_ms"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  const auto& inst = j["instruments"][0];
  for (const char* key :
       {"id", "axis_direction", "axis_point_mm", "tip_mm", "tip_px", "edges_px", "quality"}) {
    EXPECT_TRUE(inst.contains(key)) << key;
  }
  EXPECT_EQ(inst["edges_px"].size(), 2u);
  ExpectFiniteNumbers(j);
}

}  // namespace
}  // namespace endoscale

namespace endoscale {
namespace {

// Regression: with image refinement the refined fits' inlier flags belong to the image samples,
// not to the mask's edge points, which place the tip of a binary mask.
TEST(InstrumentPose, BinaryMaskWithImageRefinementKeepsTheTip) {
  RenderOptions render;
  render.supersampling = 2;
  for (uint64_t seed : {1000003ULL, 1000005ULL, 1000008ULL}) {
    const AnalyticScene scene = RandomAnalyticScene({}, seed);
    const RenderedFrame frame = RenderAnalyticScene(scene, render);
    const cv::Mat binary = (frame.labels > 0) / 255;
    const PoseEstimate e = EstimateInstrumentPoses(binary, scene.camera, frame.image);
    ASSERT_EQ(e.status, Status::kOk) << seed;
    const auto& p = e.instruments.front();
    ASSERT_TRUE(p.tip_cam) << seed;
    // Both edges were refined and their evidence weighed (on a pixel-exact mask the mask's
    // line may well be kept).
    EXPECT_TRUE(p.edge_evidence[0].image_refined && p.edge_evidence[1].image_refined);
    // The straight edges run on a little past the shaft's end; the image may correct that.
    EXPECT_TRUE(p.tip_source == TipSource::kEdgeEnd || p.tip_source == TipSource::kFinishChange);
    EXPECT_LT((*p.tip_cam - scene.instruments.front().tip_cam).norm(), 4.0) << seed;
  }
}

}  // namespace
}  // namespace endoscale

namespace endoscale {
namespace {

// An analytic scene whose first tool's wrist is a clevis `extra_radius_mm` wider than its shaft
// (0: the shaft's radius, as on the da Vinci PSM; 0.15: its bosses) and `clevis_mm` long (< 0:
// the model's), rendered with supersampling, with its tool / not-tool mask.
struct ClevisFrame {
  AnalyticScene scene;
  RenderedFrame frame;
  cv::Mat binary;
  const InstrumentModel& tool() const { return scene.instruments.front(); }
  double AngleDeg(const PoseEstimate& e) const {  // of the first solved axis to the truth
    const Eigen::Vector3d truth = tool().axis_direction_cam.normalized();
    return std::acos(std::min(1.0, std::abs(e.instruments.front().axis.direction.dot(truth)))) *
           180 / kPiForTests;
  }
};

ClevisFrame RenderClevis(uint64_t seed, double extra_radius_mm, double clevis_mm = -1) {
  ClevisFrame out;
  out.scene = RandomAnalyticScene({}, seed);
  InstrumentModel& tool = out.scene.instruments.front();
  tool.wrist_radius_mm = tool.shaft_radius_mm + extra_radius_mm;
  if (clevis_mm >= 0) tool.wrist_length_mm = clevis_mm;
  RenderOptions render;
  render.supersampling = 2;
  out.frame = RenderAnalyticScene(out.scene, render);
  out.binary = (out.frame.labels > 0) / 255;
  return out;
}

// A clevis with the shaft's radius (as on the da Vinci PSM) continues the silhouette past the
// shaft's end: from the mask alone the tip lands at the clevis' end, one wrist length too far;
// with the image, the change from the shaft's finish to the clevis' places it.
TEST(InstrumentPose, BinaryMaskFindsTheShaftEndFromTheChangeOfFinish) {
  for (uint64_t seed : {1000003ULL, 1000005ULL, 1000008ULL}) {
    const ClevisFrame f = RenderClevis(seed, 0);
    const AnalyticScene& scene = f.scene;
    const InstrumentModel& tool = f.tool();
    const RenderedFrame& frame = f.frame;
    const cv::Mat& binary = f.binary;
    const PoseEstimate from_mask = EstimateInstrumentPoses(binary, scene.camera);
    ASSERT_EQ(from_mask.status, Status::kOk) << seed;
    ASSERT_TRUE(from_mask.instruments.front().tip_cam) << seed;
    EXPECT_EQ(from_mask.instruments.front().tip_source, TipSource::kEdgeEnd);
    const double mask_error = (*from_mask.instruments.front().tip_cam - tool.tip_cam).norm();
    EXPECT_GT(mask_error, 0.6 * tool.wrist_length_mm) << seed;
    // The mask cannot tell the clevis from the shaft: its reported uncertainty says so
    // (PoseUncertaintyOptions::edge_end_run_on_mm), 2 sigma reaching the true tip.
    const InstrumentPose& at_edges_end = from_mask.instruments.front();
    for (int k = 0; k < 3; ++k) {
      EXPECT_LT(std::abs(at_edges_end.tip_cam->coeff(k) - tool.tip_cam[k]),
                2 * at_edges_end.uncertainty.point_std_mm[k])
          << seed << " axis " << k;
    }

    const PoseEstimate with_image = EstimateInstrumentPoses(binary, scene.camera, frame.image);
    ASSERT_EQ(with_image.status, Status::kOk) << seed;
    const InstrumentPose& p = with_image.instruments.front();
    ASSERT_TRUE(p.tip_cam) << seed;
    EXPECT_EQ(p.tip_source, TipSource::kFinishChange) << seed;
    EXPECT_LT((*p.tip_cam - tool.tip_cam).norm(), 2.0) << seed << ", from the mask " << mask_error;
    // The scale samples still reach over the collar, which has the shaft's radius: the
    // cylinder ends where the straight edges do, distal of the tip.
    ASSERT_TRUE(p.cylinder_end_axial_mm) << seed;
    EXPECT_LT(*p.cylinder_end_axial_mm, p.axis.AxialCoordinate(*p.tip_cam) - 3) << seed;
  }
}

// The clevis may change its own finish (bare steel past a painted collar) by more than the
// shaft's end does: the shaft's end is the change nearest the shaft, not the largest one. Here
// the distal half of each wrist, which keeps the shaft's radius, is painted white.
TEST(InstrumentPose, TheShaftsEndIsTheChangeOfFinishNearestTheShaft) {
  for (uint64_t seed : {1000003ULL, 1000005ULL, 1000008ULL}) {
    ClevisFrame f = RenderClevis(seed, 0);
    const AnalyticScene& scene = f.scene;
    const InstrumentModel& tool = f.tool();
    RenderedFrame& frame = f.frame;
    const Eigen::Vector2d shaft_end_px = scene.camera.ProjectToPixel(tool.tip_cam);
    const Eigen::Vector2d wrist_end_px = scene.camera.ProjectToPixel(
        tool.tip_cam - tool.wrist_length_mm * tool.axis_direction_cam.normalized());
    const Eigen::Vector2d along = wrist_end_px - shaft_end_px;
    int painted = 0;
    for (int v = 0; v < frame.labels.rows; ++v) {
      for (int u = 0; u < frame.labels.cols; ++u) {
        if (frame.labels.at<uint8_t>(v, u) != static_cast<uint8_t>(PartLabel::kWrist)) continue;
        const double t = (Eigen::Vector2d(u, v) - shaft_end_px).dot(along) / along.squaredNorm();
        if (t < 0.5) continue;
        frame.image.at<cv::Vec3b>(v, u) = cv::Vec3b(250, 250, 250);
        ++painted;
      }
    }
    ASSERT_GT(painted, 50) << seed;
    const PoseEstimate e =
        EstimateInstrumentPoses((frame.labels > 0) / 255, scene.camera, frame.image);
    ASSERT_EQ(e.status, Status::kOk) << seed;
    const InstrumentPose& p = e.instruments.front();
    ASSERT_TRUE(p.tip_cam) << seed;
    EXPECT_EQ(p.tip_source, TipSource::kFinishChange) << seed;
    EXPECT_LT((*p.tip_cam - tool.tip_cam).norm(), 2.0) << seed;

    // Where shaft and collar share a finish, the change found is the collar's end: the tip's
    // variance along the axis holds the collar's L^2 / 3, and the tip itself does not move.
    InstrumentPoseOptions no_collar;
    no_collar.uncertainty.finish_change_collar_mm = 0;
    const PoseEstimate without =
        EstimateInstrumentPoses((frame.labels > 0) / 255, scene.camera, frame.image, no_collar);
    ASSERT_EQ(without.status, Status::kOk) << seed;
    const InstrumentPose& q = without.instruments.front();
    ASSERT_TRUE(q.tip_cam) << seed;
    EXPECT_LT((*p.tip_cam - *q.tip_cam).norm(), 1e-9) << seed;
    const Eigen::Vector3d dir = p.axis.direction;
    const auto variance_along = [&dir](const InstrumentPose& x) {
      return dir.dot(x.uncertainty.covariance.bottomRightCorner<3, 3>() * dir);
    };
    const double collar = InstrumentPoseOptions().uncertainty.finish_change_collar_mm;
    EXPECT_NEAR(variance_along(p) - variance_along(q), collar * collar / 3, 1e-6) << seed;
  }
}

// Where the straight edges already end at the shaft's end (a thinner wrist), the image finds
// no change of finish along the shaft, and the tip stays at the edges' end.
TEST(InstrumentPose, UniformShaftFinishKeepsTheEdgesEnd) {
  RenderOptions render;
  render.supersampling = 2;
  AnalyticScene scene = RandomAnalyticScene({}, 1000003ULL);
  InstrumentModel& tool = scene.instruments.front();
  tool.wrist_length_mm = 0.5;  // the shaft ends in jaws, hardly any wrist to see
  tool.jaw_radius_mm = 0.8;
  const RenderedFrame frame = RenderAnalyticScene(scene, render);
  const PoseEstimate e =
      EstimateInstrumentPoses((frame.labels > 0) / 255, scene.camera, frame.image);
  ASSERT_EQ(e.status, Status::kOk);
  const InstrumentPose& p = e.instruments.front();
  ASSERT_TRUE(p.tip_cam);
  EXPECT_EQ(p.tip_source, TipSource::kEdgeEnd);
  EXPECT_LT((*p.tip_cam - tool.tip_cam).norm(), 2.0);
}

// Where the wrist's label runs onto the shaft (tools crossing, a segmenter's error), the rim lies
// short of the shaft's end. The image shows the shaft's finish running on to where it changes:
// the tip stays at the rim, and its uncertainty along the axis reaches the true tip. A true rim,
// where the finish changes, is left as it is.
TEST(InstrumentPose, RimShortOfTheChangeOfFinishWidensTheTipAlongTheAxis) {
  RenderOptions render;
  render.supersampling = 2;
  constexpr double kMislabelledMm = 8;
  for (uint64_t seed : {1000003ULL, 1000005ULL, 1000008ULL}) {
    const AnalyticScene scene = RandomAnalyticScene({}, seed);
    const InstrumentModel& tool = scene.instruments.front();
    const RenderedFrame frame = RenderAnalyticScene(scene, render);

    const PoseEstimate exact = EstimateInstrumentPoses(frame.labels, scene.camera, frame.image);
    ASSERT_EQ(exact.status, Status::kOk) << seed;
    const InstrumentPose& at_rim = exact.instruments.front();
    ASSERT_EQ(at_rim.tip_source, TipSource::kRim) << seed;
    EXPECT_FALSE(at_rim.tip_alternative_distal_mm)
        << seed << ": " << *at_rim.tip_alternative_distal_mm;

    // The shaft's last 8 mm labelled wrist.
    const CylinderAxis truth =
        CylinderAxis::Through(tool.tip_cam, tool.axis_direction_cam, tool.shaft_radius_mm);
    const double s_tip = truth.AxialCoordinate(tool.tip_cam);
    cv::Mat labels = frame.labels.clone();
    int relabelled = 0;
    for (int v = 0; v < labels.rows; ++v) {
      for (int u = 0; u < labels.cols; ++u) {
        if (labels.at<uint8_t>(v, u) != 1) continue;
        const auto s =
            AxialCoordinateSeen(truth, scene.camera.PixelToNormalized(Eigen::Vector2d(u, v)));
        if (s && *s - s_tip < kMislabelledMm) {
          labels.at<uint8_t>(v, u) = 2;
          ++relabelled;
        }
      }
    }
    ASSERT_GT(relabelled, 100) << seed;
    const PoseEstimate short_rim = EstimateInstrumentPoses(labels, scene.camera, frame.image);
    ASSERT_EQ(short_rim.status, Status::kOk) << seed;
    const InstrumentPose& p = short_rim.instruments.front();
    ASSERT_EQ(p.tip_source, TipSource::kRim) << seed;
    ASSERT_TRUE(p.tip_cam) << seed;
    const Eigen::Vector3d error = *p.tip_cam - tool.tip_cam;
    // The rim is the boundary's median as the near side shows it: short by about 8 mm.
    const double short_by_mm = error.dot(p.axis.direction);
    EXPECT_GT(short_by_mm, 0.6 * kMislabelledMm) << seed;
    ASSERT_TRUE(p.tip_alternative_distal_mm) << seed;
    // To within the change's window (1.5 mm) and a pixel or two.
    EXPECT_NEAR(*p.tip_alternative_distal_mm, short_by_mm, 2.5) << seed;
    for (int k = 0; k < 3; ++k) {
      EXPECT_LT(std::abs(error[k]), 2 * p.uncertainty.point_std_mm[k]) << seed << " axis " << k;
      EXPECT_LT(at_rim.uncertainty.point_std_mm[k], p.uncertainty.point_std_mm[k]) << seed;
    }
  }
}

TEST(InstrumentPose, FinishChangeOptionsAreChecked) {
  InstrumentPoseOptions options;
  options.finish.search_mm = 0;
  EXPECT_THROW(options.Check(), InputError);
  options = {};
  options.finish.min_collar_mm = 20;
  EXPECT_THROW(options.Check(), InputError);
  options = {};
  options.finish.rim_search_mm = 0;
  EXPECT_THROW(options.Check(), InputError);
  options = {};
  options.uncertainty.edge_end_run_on_mm = -1;
  EXPECT_THROW(options.Check(), InputError);
  options = {};
  options.max_edge_gap_px = 0;
  EXPECT_THROW(options.Check(), InputError);
}

}  // namespace
}  // namespace endoscale

namespace endoscale {
namespace {

// Two tools from opposite borders whose jaws touch: one region of a binary mask, split at the
// thin jaws into two instruments, each solved.
TEST(InstrumentPose, BinaryToolsTouchingAtTheJawsAreSolvedSeparately) {
  AnalyticScene scene;
  scene.tissue.base_depth_mm = 140;
  InstrumentModel left, right;
  left.tip_cam = {-19, -2, 80};
  left.axis_direction_cam = Eigen::Vector3d(-1, -0.15, -0.3).normalized();
  right.tip_cam = {19, 3, 82};
  right.axis_direction_cam = Eigen::Vector3d(1, 0.2, -0.35).normalized();
  scene.instruments = {left, right};
  const cv::Mat binary = (Render(scene).labels > 0) / 255;
  cv::Mat components;
  ASSERT_EQ(cv::connectedComponents(binary, components), 2) << "the tools must touch";
  const PoseEstimate e = EstimateInstrumentPoses(binary, scene.camera);
  ASSERT_EQ(e.instruments.size(), 2u) << e.reason;
  for (const auto& truth : scene.instruments) {
    int matched = 0;
    for (const auto& p : e.instruments) {
      if (p.status == Status::kOk && p.tip_cam && (*p.tip_cam - truth.tip_cam).norm() < 3 &&
          AngleBetweenDeg(p.axis.direction, truth.axis_direction_cam) < 2) {
        ++matched;
      }
    }
    EXPECT_EQ(matched, 1);
  }
}

}  // namespace
}  // namespace endoscale

namespace endoscale {
namespace {

double Iou(const cv::Mat& a, const cv::Mat& b) {
  return cv::countNonZero(a & b) / static_cast<double>(cv::countNonZero(a | b));
}

// The shaft a binary mask's solver found is the true shaft label, clevis collar excluded (with
// the image); with part labels it is the shaft label itself.
TEST(ShaftPixels, BinaryMaskWithImageRecoversTheShaftLabel) {
  RenderOptions render;
  render.supersampling = 2;
  for (uint64_t seed : {1000003ULL, 1000005ULL}) {
    AnalyticScene scene = RandomAnalyticScene({}, seed);
    scene.instruments.front().wrist_radius_mm = scene.instruments.front().shaft_radius_mm;
    const RenderedFrame frame = RenderAnalyticScene(scene, render);
    const cv::Mat true_shaft = frame.labels == 1;
    const cv::Mat binary = (frame.labels > 0) / 255;
    const cv::Mat from_mask =
        ShaftPixels(EstimateInstrumentPoses(binary, scene.camera), scene.camera);
    const cv::Mat with_image =
        ShaftPixels(EstimateInstrumentPoses(binary, scene.camera, frame.image), scene.camera);
    EXPECT_GT(Iou(with_image, true_shaft), 0.95) << seed;
    EXPECT_GT(Iou(with_image, true_shaft), Iou(from_mask, true_shaft)) << seed;
    const cv::Mat from_labels =
        ShaftPixels(EstimateInstrumentPoses(frame.labels, scene.camera), scene.camera);
    EXPECT_EQ(cv::countNonZero(from_labels != true_shaft), 0) << seed;
  }
  AnalyticScene empty;
  EXPECT_EQ(cv::countNonZero(ShaftPixels(
                EstimateInstrumentPoses(Render(empty).labels, empty.camera), empty.camera)),
            0);
}

}  // namespace
}  // namespace endoscale

namespace endoscale {
namespace {

// A solved pose covers its own shaft in the mask; the same axis turned by 15 deg in the image
// (about the tip's ray) covers tissue; and the option refuses a pose whose cylinder's image is
// not tool enough (here: a hole of tissue in the shaft, with a limit no hole passes).
TEST(SilhouetteFill, TellsACorrectPoseFromAWrongOne) {
  const AnalyticScene scene = RandomAnalyticScene({}, 1000003ULL);
  const cv::Mat labels = Render(scene).labels;
  const PoseEstimate e = EstimateInstrumentPoses(labels, scene.camera);
  ASSERT_EQ(e.status, Status::kOk);
  const InstrumentPose& p = e.instruments.front();
  ASSERT_TRUE(p.silhouette_fill && p.tip_cam && p.tip_px);
  EXPECT_GT(*p.silhouette_fill, 0.95);

  InstrumentPose turned = p;
  const Eigen::AngleAxisd turn(15 * kPiForTests / 180, p.tip_cam->normalized());
  turned.axis.direction = turn * p.axis.direction;
  turned.axis.point = *p.tip_cam;  // through the tip, so that the tip stays where it was
  const auto fill = SilhouetteFill(turned, scene.camera, labels > 0);
  ASSERT_TRUE(fill);
  EXPECT_LT(*fill, 0.8);

  const cv::Moments m = cv::moments(labels == 1, true);
  const cv::Point centroid(static_cast<int>(m.m10 / m.m00), static_cast<int>(m.m01 / m.m00));
  cv::Mat holed = labels.clone();
  cv::circle(holed, centroid, 6, cv::Scalar(0), cv::FILLED);
  InstrumentPoseOptions strict;
  strict.min_silhouette_fill = 0.999;
  const PoseEstimate refused = EstimateInstrumentPoses(holed, scene.camera, cv::Mat(), strict);
  ASSERT_FALSE(refused.instruments.empty());
  EXPECT_EQ(refused.instruments.front().status, Status::kDegenerate);
  EXPECT_NE(refused.instruments.front().reason.find("tool pixels"), std::string::npos);
}

// A shaft that runs on over the dark frame outside a lens's field stop is not seen there: those
// pixels are no evidence against the pose. Regression: the real EndoVis frame's solved shaft was
// refused at 52 % fill, its cylinder reaching over the frame's black side border.
TEST(SilhouetteFill, PixelsOutsideTheFieldStopDoNotCount) {
  const AnalyticScene scene = RandomAnalyticScene({}, 1000003ULL);
  const cv::Mat labels = Render(scene).labels;
  const PoseEstimate e = EstimateInstrumentPoses(labels, scene.camera);
  ASSERT_EQ(e.status, Status::kOk);
  const InstrumentPose& p = e.instruments.front();
  // The lens sees a disc that leaves out much of the shaft; there the mask has no tool pixels.
  cv::Mat seen = cv::Mat::zeros(labels.size(), CV_8U);
  cv::circle(seen, cv::Point(labels.cols / 2, labels.rows / 2), labels.rows / 3, cv::Scalar(255),
             cv::FILLED);
  const cv::Mat tool_seen = (labels > 0) & seen;
  ASSERT_GT(cv::countNonZero(tool_seen), 500) << "the shaft must be partly inside";
  const auto unseen_counted = SilhouetteFill(p, scene.camera, tool_seen);
  const auto seen_only = SilhouetteFill(p, scene.camera, tool_seen, 3, seen);
  ASSERT_TRUE(unseen_counted && seen_only);
  EXPECT_LT(*unseen_counted, 0.8);
  EXPECT_GT(*seen_only, 0.95);
}

// The field stop a segmenter found (Segmentation::field_stop) is the one the pose checks the
// silhouette in, without an image to look for it on; a misfit one is the caller's error.
TEST(SilhouetteFill, AGivenFieldStopIsWhatTheLensSees) {
  const AnalyticScene scene = RandomAnalyticScene({}, 1000003ULL);
  const cv::Mat labels = Render(scene).labels;
  cv::Mat seen = cv::Mat::zeros(labels.size(), CV_8U);
  cv::circle(seen, cv::Point(labels.cols / 2, labels.rows / 2), labels.rows / 3, cv::Scalar(255),
             cv::FILLED);
  cv::Mat labels_seen;
  labels.copyTo(labels_seen, seen);
  const PoseEstimate full_frame = EstimateInstrumentPoses(labels_seen, scene.camera);
  const PoseEstimate given =
      EstimateInstrumentPoses(labels_seen, scene.camera, cv::Mat(), {}, seen);
  ASSERT_FALSE(full_frame.instruments.empty());
  ASSERT_FALSE(given.instruments.empty());
  const InstrumentPose &a = full_frame.instruments.front(), &b = given.instruments.front();
  ASSERT_TRUE(a.silhouette_fill && b.silhouette_fill);
  EXPECT_LT(*a.silhouette_fill, 0.8);
  EXPECT_EQ(a.status, Status::kDegenerate);
  EXPECT_GT(*b.silhouette_fill, 0.95);
  EXPECT_EQ(b.status, Status::kOk) << b.reason;
  try {
    EstimateInstrumentPoses(labels_seen, scene.camera, cv::Mat(), {}, seen(cv::Rect(0, 0, 8, 8)));
    ADD_FAILURE() << "a field stop of another size";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("field stop"), std::string::npos) << e.what();
  }
  cv::Mat as_float;
  seen.convertTo(as_float, CV_32F);
  EXPECT_THROW(EstimateInstrumentPoses(labels_seen, scene.camera, cv::Mat(), {}, as_float),
               InputError);
}

}  // namespace
}  // namespace endoscale

namespace endoscale {
namespace {

LineFit FitOf(const Eigen::Vector2d& a, const Eigen::Vector2d& b, double rms, int inliers) {
  LineFit f;
  f.line = Line2::Through(a, b);
  f.centroid = 0.5 * (a + b);
  f.extent = (b - a).norm();
  f.rms_residual = rms;
  f.num_inliers = inliers;
  return f;
}

// The image's edge replaces the mask's only with evidence the mask lacks: seen along most of the
// edge, tighter, and off the mask's line by more than a pixel-exact mask's quantisation.
TEST(ChooseEdgeSource, TakesTheImageOnlyWithEvidence) {
  const EdgeChoiceOptions options;
  const LineFit mask = FitOf({100, 200}, {300, 200}, 0.6, 180);  // 201 samples along it
  const LineFit off = FitOf({100, 201.5}, {300, 201.0}, 0.15, 190);
  EdgeEvidence e = ChooseEdgeSource(mask, &off, 1.0, options);
  EXPECT_EQ(e.source, EdgeSource::kImage);
  EXPECT_NEAR(e.disagreement_px, 1.5, 1e-4);  // across a line 0.14 deg off the mask's
  EXPECT_NEAR(e.image_coverage, 190 / 201.0, 1e-9);
  // On the mask's line already (a rendered or hand-labelled mask): the mask's.
  const LineFit close = FitOf({100, 200.2}, {300, 199.85}, 0.15, 190);
  EXPECT_EQ(ChooseEdgeSource(mask, &close, 1.0, options).source, EdgeSource::kMask);
  // Seen on too little of the edge (a shadow, the background matching the shaft): the mask's.
  const LineFit sparse = FitOf({100, 201.5}, {300, 201.0}, 0.15, 80);
  EXPECT_EQ(ChooseEdgeSource(mask, &sparse, 1.0, options).source, EdgeSource::kMask);
  // Looser than the mask's boundary: the mask's.
  const LineFit loose = FitOf({100, 201.5}, {300, 201.0}, 0.9, 190);
  EXPECT_EQ(ChooseEdgeSource(mask, &loose, 1.0, options).source, EdgeSource::kMask);
  // No refined line at all.
  e = ChooseEdgeSource(mask, nullptr, 1.0, options);
  EXPECT_EQ(e.source, EdgeSource::kMask);
  EXPECT_FALSE(e.image_refined);
  EdgeChoiceOptions bad;
  bad.min_image_coverage = 1.5;
  EXPECT_THROW(bad.Check(), InputError);
}

// A segmenter's boundary lies off the silhouette (here 2 px outside it all round, as a generous
// network's does): the mask alone makes the shaft look wider, so nearer. The image's edges are
// taken, the record says so, and the axis is where the true mask with the image puts it.
// Regression: the refined line 2 px inside the mask's was oriented by a point 2 px inside, on
// the line itself, and its side flipped (the axis 180 mm off).
TEST(InstrumentPose, OffsetMaskTakesTheImagesEdges) {
  RenderOptions render;
  render.supersampling = 2;
  for (uint64_t seed : {1000003ULL, 1000005ULL, 1000008ULL}) {
    const AnalyticScene scene = RandomAnalyticScene({}, seed);
    const RenderedFrame frame = RenderAnalyticScene(scene, render);
    cv::Mat generous;
    cv::dilate(frame.labels > 0, generous, cv::getStructuringElement(cv::MORPH_ELLIPSE, {5, 5}));
    const cv::Mat binary = generous / 255;
    const PoseEstimate alone = EstimateInstrumentPoses(binary, scene.camera);
    const PoseEstimate with_image = EstimateInstrumentPoses(binary, scene.camera, frame.image);
    const PoseEstimate exact =
        EstimateInstrumentPoses((frame.labels > 0) / 255, scene.camera, frame.image);
    ASSERT_EQ(alone.status, Status::kOk) << seed;
    ASSERT_EQ(with_image.status, Status::kOk) << seed;
    ASSERT_EQ(exact.status, Status::kOk) << seed;
    const InstrumentPose& p = with_image.instruments.front();
    EXPECT_EQ(p.edge_evidence[0].source, EdgeSource::kImage) << seed;
    EXPECT_EQ(p.edge_evidence[1].source, EdgeSource::kImage) << seed;
    const nlohmann::json quality =
        ToJson(PoseFrameRecord("f", with_image, {}))["instruments"][0]["quality"];
    EXPECT_EQ(quality["edges_from"], nlohmann::json({"image", "image"}));
    EXPECT_TRUE(quality["image_edges"][0].contains("disagreement_px"));
    // How far the true tip lies off each solved axis: a shaft taken too wide is solved too near.
    const Eigen::Vector3d tip = scene.instruments.front().tip_cam;
    const auto off_axis = [&](const PoseEstimate& e) {
      const CylinderAxis& a = e.instruments.front().axis;
      const Eigen::Vector3d d = tip - a.point;
      return (d - d.dot(a.direction) * a.direction).norm();
    };
    // (Seed 1000005's scene has an error of its own, which the exact mask shares.)
    EXPECT_LT(off_axis(with_image), std::max(0.5 * off_axis(alone), off_axis(exact) + 0.05))
        << seed << ": " << off_axis(with_image) << " mm, alone " << off_axis(alone);
    const Eigen::Vector3d truth = scene.instruments.front().axis_direction_cam.normalized();
    const auto angle_deg = [&](const PoseEstimate& e) {
      const double c = std::abs(e.instruments.front().axis.direction.dot(truth));
      return std::acos(std::min(1.0, c)) * 180 / kPiForTests;
    };
    EXPECT_LT(angle_deg(with_image), std::max(1.0, angle_deg(exact) + 0.1)) << seed;
  }
}

// A binary mask's clevis a little wider than its shaft: fitted over both, the edges bend
// towards the clevis. Fitted again behind the tip the image placed, they are the shaft's.
TEST(InstrumentPose, BinaryMaskEdgesAreFittedAgainBehindTheTip) {
  double sum_with = 0, sum_without = 0;
  for (uint64_t seed : {1000003ULL, 1000005ULL, 1000008ULL}) {
    const ClevisFrame f = RenderClevis(seed, 0.15, 14);
    const AnalyticScene& scene = f.scene;
    const RenderedFrame& frame = f.frame;
    const cv::Mat& binary = f.binary;
    InstrumentPoseOptions no_refit;
    no_refit.binary_refit_margin_mm = 0;
    const PoseEstimate with = EstimateInstrumentPoses(binary, scene.camera, frame.image);
    const PoseEstimate without =
        EstimateInstrumentPoses(binary, scene.camera, frame.image, no_refit);
    ASSERT_EQ(with.status, Status::kOk) << seed;
    ASSERT_EQ(without.status, Status::kOk) << seed;
    sum_with += f.AngleDeg(with);
    sum_without += f.AngleDeg(without);
  }
  EXPECT_LT(sum_with, sum_without);
}

// Where the image shows no change of finish, the tip is the straight edges' end, which may lie
// at the end of a clevis that lines up with the shaft. The edges are then fitted again behind
// the clevis' length, not just behind the tip: here an 8 mm clevis a little wider than the
// shaft, no image.
TEST(InstrumentPose, BinaryMaskEdgesEndingOnTheClevisAreFittedBehindIt) {
  double sum_default = 0, sum_at_tip = 0;
  for (uint64_t seed : {1000003ULL, 1000005ULL, 1000008ULL}) {
    const ClevisFrame f = RenderClevis(seed, 0.15, 8);
    InstrumentPoseOptions at_tip;
    at_tip.edge_end_refit_margin_mm = at_tip.binary_refit_margin_mm;
    const PoseEstimate with = EstimateInstrumentPoses(f.binary, f.scene.camera);
    const PoseEstimate without = EstimateInstrumentPoses(f.binary, f.scene.camera, {}, at_tip);
    ASSERT_EQ(with.status, Status::kOk) << seed;
    ASSERT_EQ(without.status, Status::kOk) << seed;
    EXPECT_EQ(with.instruments.front().tip_source, TipSource::kEdgeEnd) << seed;
    // Measured: 0.004-0.065 deg behind the clevis, 0.32-4.4 deg behind the tip.
    EXPECT_LT(f.AngleDeg(with), 0.25) << seed << ": behind the tip " << f.AngleDeg(without);
    sum_default += f.AngleDeg(with);
    sum_at_tip += f.AngleDeg(without);
  }
  EXPECT_LT(sum_default, 0.3 * sum_at_tip);
}

}  // namespace
}  // namespace endoscale
