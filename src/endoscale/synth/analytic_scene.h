#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <vector>

#include "endoscale/core/camera.h"

namespace endoscale {

// Mask labels of docs/DESIGN.md (TernausNet 'parts' order).
enum class PartLabel : uint8_t { kBackground = 0, kShaft = 1, kWrist = 2, kJaws = 3 };

// One instrument, camera frame, mm. The shaft is a cylinder of radius shaft_radius_mm from the
// tip (its distal end, on the axis) along axis_direction (unit, from the tip back along the
// shaft) to infinity; beyond the tip come a thinner wrist cylinder and two jaws (thin
// cylinders opening by jaw_opening_rad in the plane given by roll_rad).
struct InstrumentModel {
  Eigen::Vector3d tip_cam = Eigen::Vector3d(0, 0, 80);
  Eigen::Vector3d axis_direction_cam = Eigen::Vector3d(1, 0, 0);
  double shaft_radius_mm = 4.5;
  double wrist_radius_mm = 3.4;
  double wrist_length_mm = 9;
  double jaw_radius_mm = 1.3;
  double jaw_length_mm = 11;
  double jaw_opening_rad = 0.5;
  double roll_rad = 0;
};

// Smooth tissue in front of the camera: the ray t (x, y, 1) meets it at depth
//   z(x, y) = base + slope_x x + slope_y y + sum_k A_k exp(-|(x, y) - c_k|^2 / (2 s_k^2)),
// floored at 1 mm.
struct TissueModel {
  struct Bump {
    double amplitude_mm = 0;
    Eigen::Vector2d center = Eigen::Vector2d::Zero();
    double sigma = 0.2;
  };
  double base_depth_mm = 120;
  double slope_x = 0;
  double slope_y = 0;
  std::vector<Bump> bumps;
  double Depth(const Eigen::Vector2d& xy) const;
};

struct AnalyticScene {
  Camera camera{CameraParams{640, 512, 500, 500, 319.5, 255.5, DistortionModel::kNone, {}}};
  TissueModel tissue;
  std::vector<InstrumentModel> instruments;
};

struct RenderOptions {
  bool render_image = true;
  int supersampling = 4;  // sub-samples per pixel side for the image (area integration)
  double noise_std = 0;   // Gaussian sensor noise, grey levels (0-255), seeded below
  uint64_t noise_seed = 1;
  void Check() const;  // throws InputError naming the field
};

// The ground truth of a rendered frame. Depth and labels are sampled at pixel centres (the
// ray through each distorted pixel centre); the image integrates each pixel's area.
struct RenderedFrame {
  cv::Mat image;         // CV_8UC3, BGR (empty unless RenderOptions::render_image)
  cv::Mat depth_mm;      // CV_32F, z of the first surface
  cv::Mat labels;        // CV_8U, PartLabel values
  cv::Mat instance_ids;  // CV_8U, 0 for tissue, i + 1 for scene.instruments[i]
};

// Casts each pixel's ray (distortion included) against the tissue and the instruments.
RenderedFrame RenderAnalyticScene(const AnalyticScene& scene, const RenderOptions& options = {});

// Nearest intersection of the ray t (x, y, 1) with instrument parts. For tests and callers
// that need the exact answer at an arbitrary ray.
struct RayHit {
  double depth_mm = 0;
  PartLabel label = PartLabel::kBackground;
  int instrument = -1;  // index into scene.instruments, -1 for tissue
  Eigen::Vector3d normal_cam = Eigen::Vector3d::Zero();
};
RayHit CastRay(const AnalyticScene& scene, const Eigen::Vector2d& ray_xy);

// Random scenes for the pose accuracy protocol: 640x512 (or `size`), focal length uniform in
// [focal_min, focal_max], the tip `tip_depth_min..max` mm away and projecting inside the
// central 60 % of the image, the shaft of radius `radius_mm` running from the tip towards the
// camera at `elevation_min..max` degrees to the image plane and leaving through a border; with
// `distortion`, k1 uniform in [k1_min, k1_max] and k2 = 0.9 k1^2 (which keeps the radial map
// monotonic over the image). Tissue lies behind the tips. Deterministic for a seed.
struct RandomSceneOptions {
  int width = 640, height = 512;
  double focal_min = 450, focal_max = 750;
  double tip_depth_min_mm = 45, tip_depth_max_mm = 110;
  double elevation_min_deg = 10, elevation_max_deg = 60;
  double radius_mm = 4.5;
  bool distortion = false;
  double k1_min = -0.35, k1_max = -0.15;
  int num_instruments = 1;
  double min_visible_shaft_px = 80;  // visible shaft length, so that both edges can be fitted
  void Check() const;
};
AnalyticScene RandomAnalyticScene(const RandomSceneOptions& options, uint64_t seed);

}  // namespace endoscale
