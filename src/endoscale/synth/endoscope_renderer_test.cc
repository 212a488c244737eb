#include "endoscale/synth/endoscope_renderer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "endoscale/core/errors.h"
#include "endoscale/synth/psm_meshes.h"

namespace endoscale {
namespace {

SynthSequenceOptions SmallOptions() {
  SynthSequenceOptions o;
  o.width = 320;
  o.height = 256;
  return o;
}

// Depth z of the ray t (x, y, 1) on the infinite cylinder, docs/DESIGN.md's formula, written again
// here so that the renderer is checked against an independent implementation.
double CylinderDepth(const Eigen::Vector3d& r, const SynthInstrument& s) {
  const Eigen::Vector3d a = s.axis_direction_cam.normalized();
  const Eigen::Vector3d r_perp = r - r.dot(a) * a;
  const Eigen::Vector3d p_perp = s.tip_cam - s.tip_cam.dot(a) * a;
  const double A = r_perp.squaredNorm(), B = r_perp.dot(p_perp);
  const double C = p_perp.squaredNorm() - s.radius_mm * s.radius_mm;
  const double disc = B * B - A * C;
  return disc < 0 ? NAN : (B - std::sqrt(disc)) / A;
}

Eigen::Vector3d PixelRay(const Camera& camera, int u, int v) {
  return camera.PixelToNormalized(Eigen::Vector2d(u, v)).homogeneous();
}

TEST(EndoscopeRenderer, ShaftPixelsHaveTheRecordedCylindersDepth) {
  long checked = 0;
  for (uint64_t seed : {1, 2, 3, 4}) {
    const SynthSequence sequence(SmallOptions(), seed);  // random distortion, 1-3 instruments
    EndoscopeRenderOptions render;
    render.render_image = false;
    const EndoscopeRenderer renderer(sequence, render);
    for (int frame : {0, 7}) {
      const RenderedFrame f = renderer.Render(frame);
      const SynthFrameState state = sequence.State(frame);
      double worst = 0;
      for (int v = 0; v < f.labels.rows; ++v) {
        for (int u = 0; u < f.labels.cols; ++u) {
          if (f.labels.at<uint8_t>(v, u) != static_cast<uint8_t>(PartLabel::kShaft)) continue;
          const int id = f.instance_ids.at<uint8_t>(v, u) - 1;
          ASSERT_GE(id, 0);
          ASSERT_LT(id, static_cast<int>(state.instruments.size()));
          const SynthInstrument& s = state.instruments[id];
          const Eigen::Vector3d r = PixelRay(sequence.camera(), u, v);
          const double expected = CylinderDepth(r, s);
          ASSERT_TRUE(std::isfinite(expected))
              << "shaft label off the cylinder at " << u << "," << v;
          worst = std::max(worst, std::abs(f.depth_mm.at<float>(v, u) - expected));
          // On the shaft's side of the tip, not beyond it.
          EXPECT_GE((expected * r - s.tip_cam).dot(s.axis_direction_cam), -1e-6);
          ++checked;
        }
      }
      EXPECT_LT(worst, 0.01) << "seed " << seed << " frame " << frame;
    }
  }
  EXPECT_GT(checked, 5000);  // the check saw shafts
}

// Also with tubes on the wall (seed 8 with up to 8: the wall's radius then includes them).
TEST(EndoscopeRenderer, LabelsAgreeWithTheGeometry) {
  for (uint64_t seed : {5, 6, 7, 8}) {
    SynthSequenceOptions options = SmallOptions();
    if (seed == 8) options.max_tubes = 8;
    const SynthSequence sequence(options, seed);
    if (seed == 8) ASSERT_FALSE(sequence.cavity().tubes.empty());
    EndoscopeRenderOptions render;
    render.render_image = false;
    const EndoscopeRenderer renderer(sequence, render);
    const int frame = 3;
    const RenderedFrame f = renderer.Render(frame);
    const SynthFrameState state = sequence.State(frame);
    int tissue = 0, tissue_off_wall = 0, parts = 0, parts_misplaced = 0, hidden_shaft = 0;
    for (int v = 0; v < f.labels.rows; ++v) {
      for (int u = 0; u < f.labels.cols; ++u) {
        const float depth = f.depth_mm.at<float>(v, u);
        if (depth <= 0) continue;  // outside the field stop
        const Eigen::Vector3d r = PixelRay(sequence.camera(), u, v);
        const Eigen::Vector3d p_cam = depth * r;
        const auto label = static_cast<PartLabel>(f.labels.at<uint8_t>(v, u));
        // Nothing is drawn behind a shaft that the ray meets in front of it.
        for (const SynthInstrument& s : state.instruments) {
          const double t = CylinderDepth(r, s);
          if (std::isfinite(t) && t > 0 && (t * r - s.tip_cam).dot(s.axis_direction_cam) > 0.01 &&
              t < depth - 1e-3) {
            ++hidden_shaft;
          }
        }
        if (label == PartLabel::kBackground) {
          ASSERT_EQ(f.instance_ids.at<uint8_t>(v, u), 0);
          ++tissue;
          const Eigen::Vector3d p_world = state.world_from_cam * p_cam;
          const double wall = sequence.cavity().Radius(p_world.normalized());
          tissue_off_wall += std::abs(p_world.norm() - wall) > 0.5;
        } else if (label != PartLabel::kShaft) {
          const int id = f.instance_ids.at<uint8_t>(v, u) - 1;
          ASSERT_GE(id, 0);
          const SynthInstrument& s = state.instruments[id];
          const double along = (p_cam - s.tip_cam).dot(s.axis_direction_cam);
          const double radial = (p_cam - s.tip_cam - along * s.axis_direction_cam).norm();
          ++parts;
          // Wrist and jaws lie beyond the tip, within the tool's distal length and reach.
          parts_misplaced += along > 0.05 || along < -DistalLengthMm(s.radius_mm) - 0.5 ||
                             radial > 2.5 * s.radius_mm;
        }
      }
    }
    EXPECT_GT(tissue, 1000);
    EXPECT_EQ(tissue_off_wall, 0) << "seed " << seed;
    EXPECT_GT(parts, 50) << "seed " << seed;
    EXPECT_EQ(parts_misplaced, 0) << "seed " << seed;
    EXPECT_EQ(hidden_shaft, 0) << "seed " << seed;
  }
}

// Tubes bring the wall nearer where the camera sees them, and only there: no tissue pixel is
// farther than without them, and the image changes with the geometry.
TEST(EndoscopeRenderer, TubesBringTheWallNearer) {
  SynthSequenceOptions plain = SmallOptions(), tubes = SmallOptions();
  plain.min_instruments = plain.max_instruments = 0;
  tubes.min_instruments = tubes.max_instruments = 0;
  tubes.max_tubes = 8;
  const SynthSequence a(plain, 8), b(tubes, 8);
  const RenderedFrame fa = EndoscopeRenderer(a).Render(2), fb = EndoscopeRenderer(b).Render(2);
  int nearer = 0, farther = 0;
  for (int v = 0; v < fa.depth_mm.rows; ++v) {
    for (int u = 0; u < fa.depth_mm.cols; ++u) {
      const float da = fa.depth_mm.at<float>(v, u), db = fb.depth_mm.at<float>(v, u);
      if (da <= 0 || db <= 0) continue;
      nearer += db < da - 1.0f;
      farther += db > da + 0.3f;  // the mesh's tessellation error, not a tube
    }
  }
  EXPECT_GT(nearer, 500);
  EXPECT_EQ(farther, 0);
  EXPECT_GT(cv::norm(fa.image, fb.image, cv::NORM_L1), 0);
}

// Mean absolute grey-level difference between frame a and frame b warped onto it through
// a's depth and the relative pose cam_b_from_cam_a, over tissue pixels seen in both.
double PhotometricError(const SynthSequence& sequence, const RenderedFrame& a,
                        const RenderedFrame& b, const Eigen::Isometry3d& cam_b_from_cam_a,
                        double* depth_error = nullptr) {
  const Camera& camera = sequence.camera();
  double sum = 0;
  long n = 0;
  std::vector<double> depth_errors;
  for (int v = 0; v < a.labels.rows; v += 2) {
    for (int u = 0; u < a.labels.cols; u += 2) {
      const float depth = a.depth_mm.at<float>(v, u);
      if (depth <= 0 || a.labels.at<uint8_t>(v, u) != 0) continue;
      const Eigen::Vector3d p_b = cam_b_from_cam_a * (depth * PixelRay(camera, u, v));
      const Eigen::Vector2d px = camera.ProjectToPixel(p_b);
      const int ub = static_cast<int>(std::lround(px.x())),
                vb = static_cast<int>(std::lround(px.y()));
      if (ub < 1 || vb < 1 || ub >= b.labels.cols - 2 || vb >= b.labels.rows - 2) continue;
      if (b.labels.at<uint8_t>(vb, ub) != 0 || b.depth_mm.at<float>(vb, ub) <= 0) continue;
      cv::Mat patch;
      cv::getRectSubPix(b.image, cv::Size(1, 1),
                        cv::Point2f(static_cast<float>(px.x()), static_cast<float>(px.y())), patch);
      const cv::Vec3b pa = a.image.at<cv::Vec3b>(v, u), pb = patch.at<cv::Vec3b>(0, 0);
      for (int c = 0; c < 3; ++c) sum += std::abs(pa[c] - pb[c]) / 3.0;
      ++n;
      cv::Mat depth_b;
      cv::getRectSubPix(b.depth_mm, cv::Size(1, 1),
                        cv::Point2f(static_cast<float>(px.x()), static_cast<float>(px.y())),
                        depth_b);
      depth_errors.push_back(std::abs(p_b.z() - depth_b.at<float>(0, 0)));
    }
  }
  if (depth_error) {
    std::nth_element(depth_errors.begin(), depth_errors.begin() + depth_errors.size() / 2,
                     depth_errors.end());
    *depth_error = depth_errors[depth_errors.size() / 2];
  }
  EXPECT_GT(n, 2000);
  return sum / n;
}

TEST(EndoscopeRenderer, RecordedCameraMotionReprojectsOneFrameOntoTheNext) {
  SynthSequenceOptions o = SmallOptions();
  o.smoke_probability = 0;  // smoke drifts independently of the camera
  for (uint64_t seed : {11, 12}) {
    const SynthSequence sequence(o, seed);
    EndoscopeRenderOptions render;
    render.noise = false;
    const EndoscopeRenderer renderer(sequence, render);
    const int t = 10;
    const RenderedFrame a = renderer.Render(t), b = renderer.Render(t + 1);
    const Eigen::Isometry3d world_from_a = sequence.State(t).world_from_cam;
    const Eigen::Isometry3d world_from_b = sequence.State(t + 1).world_from_cam;
    const Eigen::Isometry3d b_from_a = world_from_b.inverse() * world_from_a;
    ASSERT_GT(b_from_a.translation().norm(), 0.2)
        << "the camera must move for the test to mean anything";
    double depth_error = 0;
    const double right = PhotometricError(sequence, a, b, b_from_a, &depth_error);
    EXPECT_LT(depth_error, 0.05);  // mm: the depth maps agree through the recorded motion
    Eigen::Isometry3d shifted = b_from_a;
    shifted.translation() += Eigen::Vector3d(2.0, 0, 0);  // mm
    Eigen::Isometry3d turned = b_from_a;
    turned.linear() = Eigen::AngleAxisd(M_PI / 180, Eigen::Vector3d::UnitY()) * b_from_a.linear();
    const double wrong = std::min({PhotometricError(sequence, a, b, Eigen::Isometry3d::Identity()),
                                   PhotometricError(sequence, a, b, b_from_a.inverse()),
                                   PhotometricError(sequence, a, b, shifted),
                                   PhotometricError(sequence, a, b, turned)});
    EXPECT_LT(right, 0.5 * wrong) << "seed " << seed << ": right " << right << ", wrong " << wrong;
    std::cout << "seed " << seed << ": photometric error " << right
              << " grey levels with the recorded "
              << "motion, " << wrong << " with the best wrong pose; depth agreement " << depth_error
              << " mm (median)\n";
  }
}

TEST(EndoscopeRenderer, SameSequenceAndFrameGiveTheSameBytesWhateverTheThreadCount) {
  SynthSequenceOptions o = SmallOptions();
  o.smoke_probability = 1;
  o.motion_blur_probability = 1;
  const SynthSequence one(o, 21), again(o, 21), other(o, 22);
  EndoscopeRenderOptions single, dual;
  single.threads = 1;
  dual.threads = 2;
  const RenderedFrame a = EndoscopeRenderer(one, single).Render(4);
  const RenderedFrame b = EndoscopeRenderer(again, dual).Render(4);
  const RenderedFrame c = EndoscopeRenderer(other, dual).Render(4);
  EXPECT_EQ(cv::norm(a.image, b.image, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(a.depth_mm, b.depth_mm, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(a.labels, b.labels, cv::NORM_INF), 0);
  EXPECT_GT(cv::norm(a.image, c.image, cv::NORM_L1), 0);
}

// The surgical look changes how things look, and what is seen only where it letterboxes the view.
TEST(EndoscopeRenderer, TheSurgicalLookChangesTheImageAndNotTheTruth) {
  SynthSequenceOptions classic = SmallOptions(), surgical = SmallOptions();
  surgical.look = SynthLook::kSurgical;
  // Seed 18 is the first letterboxed view (a quarter of the views without a circle are).
  const std::vector<uint64_t> seeds = {1, 2, 18};
  int letterboxed = 0;
  for (const uint64_t seed : seeds) {
    const SynthSequence a(classic, seed), b(surgical, seed);
    EXPECT_TRUE(a.appearance().shafts.empty());
    EXPECT_EQ(b.appearance().shafts.size(), 3u);
    const RenderedFrame fa = EndoscopeRenderer(a).Render(2), fb = EndoscopeRenderer(b).Render(2);
    cv::Mat seen(fa.image.size(), CV_8U, cv::Scalar(255));
    const Appearance& look = b.appearance();
    if (look.letterbox > 0) {
      ++letterboxed;
      EXPECT_EQ(a.appearance().field_stop, 0) << seed;  // only views without a circle
      const double cx = (fa.image.cols - 1) / 2.0, half = look.letterbox * fa.image.cols / 2;
      for (int u = 0; u < fa.image.cols; ++u) {
        if (std::abs(u - cx) <= half) continue;
        seen.col(u).setTo(0);
        EXPECT_EQ(cv::countNonZero(fb.depth_mm.col(u)), 0) << seed << ", column " << u;
        EXPECT_EQ(cv::countNonZero(fb.labels.col(u)), 0) << seed << ", column " << u;
        cv::Mat bar;
        cv::absdiff(fb.image.col(u), cv::Scalar::all(std::round(look.letterbox_level)), bar);
        EXPECT_EQ(cv::norm(bar, cv::NORM_INF), 0) << seed << ", column " << u;  // one grey
      }
    }
    const cv::Mat unseen = seen == 0;
    cv::Mat depth_a = fa.depth_mm.clone(), labels_a = fa.labels.clone(),
            ids_a = fa.instance_ids.clone();
    depth_a.setTo(0, unseen);
    labels_a.setTo(0, unseen);
    ids_a.setTo(0, unseen);
    EXPECT_EQ(cv::norm(depth_a, fb.depth_mm, cv::NORM_INF), 0) << seed;
    EXPECT_EQ(cv::norm(labels_a, fb.labels, cv::NORM_INF), 0) << seed;
    EXPECT_EQ(cv::norm(ids_a, fb.instance_ids, cv::NORM_INF), 0) << seed;
    const cv::Mat shaft = fb.labels == static_cast<int>(PartLabel::kShaft);
    if (cv::countNonZero(shaft) < 100) continue;
    cv::Mat difference;
    cv::absdiff(fa.image, fb.image, difference);
    EXPECT_GT(cv::mean(difference, shaft)[0], 2.0) << seed;
  }
  EXPECT_EQ(letterboxed, 1);
}

TEST(EndoscopeRenderer, NoInstrumentsMeansOnlyTissue) {
  SynthSequenceOptions o = SmallOptions();
  o.min_instruments = o.max_instruments = 0;
  const SynthSequence sequence(o, 3);
  const RenderedFrame f = EndoscopeRenderer(sequence).Render(0);
  EXPECT_EQ(cv::countNonZero(f.labels), 0);
  EXPECT_EQ(sequence.State(0).instruments.size(), 0u);
  EXPECT_GT(cv::countNonZero(f.depth_mm > 0), f.depth_mm.total() / 2);
}

TEST(EndoscopeRenderer, StrongDistortionKeepsShaftDepthsExact) {
  SynthSequenceOptions o = SmallOptions();
  o.distortion = SynthDistortion::kFixed;
  o.distortion_coefficients = {-0.4, 0.144, 0.001, -0.001};
  o.min_instruments = o.max_instruments = 3;
  const SynthSequence sequence(o, 8);
  EndoscopeRenderOptions render;
  render.render_image = false;
  const RenderedFrame f = EndoscopeRenderer(sequence, render).Render(2);
  const SynthFrameState state = sequence.State(2);
  int n = 0;
  for (int v = 0; v < f.labels.rows; ++v) {
    for (int u = 0; u < f.labels.cols; ++u) {
      if (f.labels.at<uint8_t>(v, u) != 1) continue;
      const SynthInstrument& s = state.instruments[f.instance_ids.at<uint8_t>(v, u) - 1];
      ASSERT_NEAR(f.depth_mm.at<float>(v, u), CylinderDepth(PixelRay(sequence.camera(), u, v), s),
                  0.01);
      ++n;
    }
  }
  EXPECT_GT(n, 500);
}

TEST(EndoscopeRenderer, InstrumentsEnterFromTheBordersWithTipsInView) {
  int shafts_at_border = 0, instruments = 0;
  SynthSequenceOptions o = SmallOptions();
  o.field_stop_probability = 0;  // with one, shafts leave the lit circle instead
  for (uint64_t seed = 30; seed < 36; ++seed) {
    const SynthSequence sequence(o, seed);
    EndoscopeRenderOptions render;
    render.render_image = false;
    const RenderedFrame f = EndoscopeRenderer(sequence, render).Render(0);
    for (const SynthInstrument& s : sequence.State(0).instruments) {
      ++instruments;
      EXPECT_GT(s.tip_cam.z(), 0);
      cv::Mat shaft = (f.instance_ids == s.id + 1) & (f.labels == 1);
      const cv::Rect inner(1, 1, shaft.cols - 2, shaft.rows - 2);
      const bool at_border = cv::countNonZero(shaft) - cv::countNonZero(shaft(inner)) > 0;
      if (!at_border)
        std::cout << "seed " << seed << " instrument " << s.id << ": " << cv::countNonZero(shaft)
                  << " shaft px, tip " << s.tip_cam.transpose() << " axis "
                  << s.axis_direction_cam.transpose() << "\n";
      shafts_at_border += at_border;
    }
  }
  EXPECT_GE(shafts_at_border, instruments - 1);  // one may hide behind another
}

TEST(SynthSequence, AnySeedGivesAValidSequence) {
  SynthSequenceOptions o;
  o.width = 64;
  o.height = 64;
  for (uint64_t seed = 0; seed < 20; ++seed) {
    const SynthSequence sequence(o, seed * 7919 + 13);
    for (const SynthInstrument& s : sequence.State(0).instruments) {
      EXPECT_NEAR(s.axis_direction_cam.norm(), 1, 1e-9);
      EXPECT_GT(s.tip_cam.z(), 0) << "seed " << seed;
    }
  }
}

// --camera-speed scales the time along the endoscope's path, not the path: at speed 2 frame f is
// speed 1's frame 2f, speed 0 stands still, and at every allowed speed the endoscope stays inside
// the cavity (scaling the path's extent took it through the wall from speed 6 on).
TEST(SynthSequence, CameraSpeedIsTimeAlongTheSamePathInsideTheCavity) {
  SynthSequenceOptions o;
  o.width = 64;
  o.height = 64;
  for (uint64_t seed = 0; seed < 5; ++seed) {
    o.camera_speed = 1;
    const SynthSequence normal(o, seed);
    o.camera_speed = 2;
    const SynthSequence twice(o, seed);
    o.camera_speed = 0;
    const SynthSequence still(o, seed);
    for (int f : {1, 7, 30}) {
      EXPECT_TRUE(twice.State(f).world_from_cam.isApprox(normal.State(2 * f).world_from_cam, 1e-9))
          << "seed " << seed << " frame " << f;
      EXPECT_TRUE(still.State(f).world_from_cam.isApprox(still.State(0).world_from_cam, 1e-12));
    }
    o.camera_speed = 10;
    const SynthSequence fastest(o, seed);
    for (int f = 0; f < 200; f += 3) {
      const Eigen::Vector3d centre = fastest.State(f).world_from_cam.translation();
      EXPECT_LT(centre.norm(), fastest.cavity().Radius(centre.normalized()))
          << "seed " << seed << " frame " << f;
    }
  }
}

// Through a port: at every frame and speed the optical axis passes through the port, which is on
// the cavity's wall behind the camera; the camera slides along it by at most 8 mm, stays inside
// the cavity, and its instruments start in view as under kWander.
TEST(SynthSequence, ThroughAPortTheOpticalAxisPassesThroughThePort) {
  SynthSequenceOptions o;
  o.width = 64;
  o.height = 64;
  o.camera_motion = SynthCameraMotion::kPort;
  for (uint64_t seed = 0; seed < 5; ++seed) {
    for (double speed : {1.0, 10.0}) {
      o.camera_speed = speed;
      const SynthSequence sequence(o, seed);
      ASSERT_TRUE(sequence.port_world().has_value());
      const Eigen::Vector3d port = *sequence.port_world();
      EXPECT_NEAR(port.norm(), sequence.cavity().Radius(port.normalized()), 1e-3);
      double nearest = 1e9, farthest = 0;
      for (int f = 0; f < 200; f += 5) {
        const Eigen::Isometry3d world_from_cam = sequence.State(f).world_from_cam;
        const Eigen::Vector3d from_port = world_from_cam.translation() - port;
        const Eigen::Vector3d axis = world_from_cam.linear().col(2);
        EXPECT_LT(from_port.normalized().cross(axis).norm(), 1e-9) << "seed " << seed;
        EXPECT_GT(from_port.dot(axis), 0);  // the port is behind the camera
        const Eigen::Vector3d centre = world_from_cam.translation();
        EXPECT_LT(centre.norm(), sequence.cavity().Radius(centre.normalized()));
        nearest = std::min(nearest, from_port.norm());
        farthest = std::max(farthest, from_port.norm());
      }
      EXPECT_LE(farthest - nearest, 16 + 1e-9);
      if (speed == 10) {
        EXPECT_GT(farthest - nearest, 0.5);  // it zooms
      }
      for (const SynthInstrument& s : sequence.State(0).instruments) EXPECT_GT(s.tip_cam.z(), 0);
    }
  }
  o.camera_motion = SynthCameraMotion::kWander;
  EXPECT_FALSE(SynthSequence(o, 1).port_world().has_value());
  EXPECT_EQ(ParseSynthCameraMotion(ToString(SynthCameraMotion::kPort), "x"),
            SynthCameraMotion::kPort);
  EXPECT_THROW(ParseSynthCameraMotion("pivot", "--camera-motion"), InputError);
}

double HorizontalFovDeg(const Camera& camera) {
  return 2 * std::atan(0.5 * camera.width() / camera.params().fx) * 180 / M_PI;
}

TEST(SynthSequenceOptions, TheFieldOfViewIsDrawnInTheGivenRange) {
  SynthSequenceOptions defaults = SmallOptions(), wide = SmallOptions();
  SetHorizontalFieldOfView(wide, 80, 100, "test");
  double widest = 0, narrowest = 180;
  for (uint64_t seed = 1; seed <= 12; ++seed) {
    const double fov_default = HorizontalFovDeg(SynthSequence(defaults, seed).camera());
    EXPECT_GE(fov_default, 58.0);
    EXPECT_LE(fov_default, 75.3);
    const double fov = HorizontalFovDeg(SynthSequence(wide, seed).camera());
    EXPECT_GE(fov, 80 - 1e-9);
    EXPECT_LE(fov, 100 + 1e-9);
    widest = std::max(widest, fov);
    narrowest = std::min(narrowest, fov);
  }
  EXPECT_GT(widest - narrowest, 5);                // drawn, not fixed
  SetHorizontalFieldOfView(wide, 70, 70, "test");  // one lens
  EXPECT_NEAR(HorizontalFovDeg(SynthSequence(wide, 3).camera()), 70, 1e-9);
  EXPECT_THROW(SetHorizontalFieldOfView(wide, 90, 60, "test"), InputError);
  EXPECT_THROW(SetHorizontalFieldOfView(wide, 5, 60, "test"), InputError);
  EXPECT_THROW(SetHorizontalFieldOfView(wide, 60, 170, "test"), InputError);
}

TEST(SynthSequenceOptions, NamesTheBadField) {
  SynthSequenceOptions o;
  o.width = 10;
  EXPECT_THROW(
      try { o.Check(); } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("size"), std::string::npos);
        throw;
      },
      InputError);
  o = {};
  o.radius_mm = -1;
  EXPECT_THROW(o.Check(), InputError);
  o = {};
  o.max_instruments = 4;
  EXPECT_THROW(o.Check(), InputError);
  o = {};
  o.max_tubes = 9;
  EXPECT_THROW(o.Check(), InputError);
  o = {};
  o.distortion = SynthDistortion::kFixed;
  o.distortion_coefficients = {0.1};
  EXPECT_THROW(o.Check(), InputError);
  EXPECT_THROW(SynthSequence(o, 1), InputError);
}

}  // namespace
}  // namespace endoscale
