#include "endoscale/synth/analytic_scene.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/core.hpp>
#include <random>

#include "endoscale/core/errors.h"
#include "endoscale/synth/ray_cylinder.h"

namespace endoscale {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

Eigen::Vector3d Perpendicular(const Eigen::Vector3d& a) {
  const Eigen::Vector3d helper =
      std::abs(a.z()) < 0.9 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX();
  return a.cross(helper).normalized();
}

// Nearest instrument part along the ray, over all instruments.
RayHit CastInstruments(const AnalyticScene& scene, const Eigen::Vector3d& r) {
  RayHit best;
  best.depth_mm = kInf;
  for (size_t i = 0; i < scene.instruments.size(); ++i) {
    const InstrumentModel& m = scene.instruments[i];
    const Eigen::Vector3d a = m.axis_direction_cam.normalized();
    auto consider = [&](const CylinderHit& h, PartLabel label) {
      if (h.t < best.depth_mm) {
        best.depth_mm = h.t;  // r_z = 1: t is the depth
        best.label = label;
        best.instrument = static_cast<int>(i);
        best.normal_cam = h.normal;
      }
    };
    consider(IntersectCappedCylinder(r, m.tip_cam, a, 1e7, m.shaft_radius_mm), PartLabel::kShaft);
    const Eigen::Vector3d wrist_end = m.tip_cam - m.wrist_length_mm * a;
    consider(IntersectCappedCylinder(r, wrist_end, a, m.wrist_length_mm, m.wrist_radius_mm),
             PartLabel::kWrist);
    const Eigen::Vector3d e0 = Perpendicular(a);
    const Eigen::Vector3d e = std::cos(m.roll_rad) * e0 + std::sin(m.roll_rad) * a.cross(e0);
    for (double side : {-1.0, 1.0}) {
      const Eigen::Vector3d jaw_dir =
          (-a * std::cos(m.jaw_opening_rad / 2) + side * e * std::sin(m.jaw_opening_rad / 2))
              .normalized();
      consider(IntersectCappedCylinder(r, wrist_end, jaw_dir, m.jaw_length_mm, m.jaw_radius_mm),
               PartLabel::kJaws);
    }
  }
  return best;
}

Eigen::Vector3d TissueNormal(const TissueModel& tissue, const Eigen::Vector2d& xy) {
  const double h = 1e-4;
  auto point = [&](double x, double y) -> Eigen::Vector3d {
    return Eigen::Vector3d(x, y, 1) * tissue.Depth({x, y});
  };
  const Eigen::Vector3d dx = point(xy.x() + h, xy.y()) - point(xy.x() - h, xy.y());
  const Eigen::Vector3d dy = point(xy.x(), xy.y() + h) - point(xy.x(), xy.y() - h);
  Eigen::Vector3d n = dy.cross(dx).normalized();
  if (n.z() > 0) n = -n;  // towards the camera
  return n;
}

// Simple shading for an endoscope: the light sits at the camera, inverse-square fall-off,
// Lambert plus a Blinn-Phong highlight (light and view directions coincide).
Eigen::Vector3d Shade(const RayHit& hit, const Eigen::Vector3d& r) {
  const Eigen::Vector3d p = hit.depth_mm * r;
  const double dist = p.norm();
  const Eigen::Vector3d to_light = -p / dist;
  const double cos_i = std::max(0.0, hit.normal_cam.dot(to_light));
  const double falloff = std::min(1.6, (70.0 * 70.0) / (dist * dist));
  Eigen::Vector3d albedo = Eigen::Vector3d::Zero();  // BGR, set for every part below
  double specular = 0, shininess = 1;
  switch (hit.label) {
    case PartLabel::kBackground: {
      const double texture = 0.85 + 0.08 * std::sin(0.9 * p.x() + 0.4 * p.y()) +
                             0.07 * std::sin(1.7 * p.y() - 0.6 * p.x());
      albedo = Eigen::Vector3d(0.30, 0.33, 0.78) * texture;
      specular = 0.25;
      shininess = 30;
      break;
    }
    case PartLabel::kShaft:
      albedo = Eigen::Vector3d(0.22, 0.22, 0.23);
      specular = 0.5;
      shininess = 60;
      break;
    case PartLabel::kWrist:
      albedo = Eigen::Vector3d(0.45, 0.46, 0.47);
      specular = 0.6;
      shininess = 40;
      break;
    case PartLabel::kJaws:
      albedo = Eigen::Vector3d(0.55, 0.56, 0.58);
      specular = 0.7;
      shininess = 40;
      break;
  }
  const double ambient = 0.25;
  const Eigen::Vector3d colour =
      falloff * (albedo * (ambient + 0.75 * cos_i) +
                 Eigen::Vector3d::Constant(specular * std::pow(cos_i, shininess)));
  return colour;
}

}  // namespace

double TissueModel::Depth(const Eigen::Vector2d& xy) const {
  double z = base_depth_mm + slope_x * xy.x() + slope_y * xy.y();
  for (const Bump& b : bumps) {
    z += b.amplitude_mm * std::exp(-(xy - b.center).squaredNorm() / (2 * b.sigma * b.sigma));
  }
  return std::max(z, 1.0);
}

void RenderOptions::Check() const {
  if (supersampling < 1 || supersampling > 16) {
    throw InputError("RenderOptions",
                     "supersampling must be in [1, 16], got " + std::to_string(supersampling));
  }
  if (!(noise_std >= 0)) throw InputError("RenderOptions", "noise_std must be >= 0");
}

RayHit CastRay(const AnalyticScene& scene, const Eigen::Vector2d& ray_xy) {
  const Eigen::Vector3d r = ray_xy.homogeneous();
  RayHit hit = CastInstruments(scene, r);
  const double tissue_z = scene.tissue.Depth(ray_xy);
  if (tissue_z < hit.depth_mm) {
    hit.depth_mm = tissue_z;
    hit.label = PartLabel::kBackground;
    hit.instrument = -1;
    hit.normal_cam = TissueNormal(scene.tissue, ray_xy);
  }
  return hit;
}

RenderedFrame RenderAnalyticScene(const AnalyticScene& scene, const RenderOptions& options) {
  options.Check();
  const Camera& camera = scene.camera;
  const int W = camera.width(), H = camera.height();

  // Normalised coordinates of every pixel centre on a grid one pixel wider on each side, so
  // that sub-pixel samples can be interpolated from it: the undistortion map is smooth and
  // its bilinear error over a pixel is far below a pixel's footprint.
  const int GW = W + 2, GH = H + 2;
  std::vector<Eigen::Vector2d> grid_px;
  grid_px.reserve(static_cast<size_t>(GW) * GH);
  for (int v = -1; v <= H; ++v) {
    for (int u = -1; u <= W; ++u) grid_px.emplace_back(u, v);
  }
  const std::vector<Eigen::Vector2d> grid_xy = camera.PixelsToNormalized(grid_px);
  auto grid_at = [&](int u, int v) -> const Eigen::Vector2d& {
    return grid_xy[static_cast<size_t>(v + 1) * GW + (u + 1)];
  };
  const bool distorted = camera.HasDistortion();
  auto ray_at = [&](double u, double v) -> Eigen::Vector2d {
    if (!distorted) return camera.IdealToNormalized({u, v});
    const int u0 = std::clamp(static_cast<int>(std::floor(u)), -1, W - 1);
    const int v0 = std::clamp(static_cast<int>(std::floor(v)), -1, H - 1);
    const double fu = u - u0, fv = v - v0;
    return (1 - fu) * (1 - fv) * grid_at(u0, v0) + fu * (1 - fv) * grid_at(u0 + 1, v0) +
           (1 - fu) * fv * grid_at(u0, v0 + 1) + fu * fv * grid_at(u0 + 1, v0 + 1);
  };

  RenderedFrame frame;
  frame.depth_mm.create(H, W, CV_32F);
  frame.labels.create(H, W, CV_8U);
  frame.instance_ids.create(H, W, CV_8U);
  cv::parallel_for_(cv::Range(0, H), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v) {
      for (int u = 0; u < W; ++u) {
        const RayHit hit = CastRay(scene, grid_at(u, v));
        frame.depth_mm.at<float>(v, u) = static_cast<float>(hit.depth_mm);
        frame.labels.at<uint8_t>(v, u) = static_cast<uint8_t>(hit.label);
        frame.instance_ids.at<uint8_t>(v, u) = static_cast<uint8_t>(hit.instrument + 1);
      }
    }
  });
  if (!options.render_image) return frame;

  const int S = options.supersampling;
  cv::Mat linear(H, W, CV_32FC3);
  cv::parallel_for_(cv::Range(0, H), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v) {
      for (int u = 0; u < W; ++u) {
        Eigen::Vector3d sum = Eigen::Vector3d::Zero();
        for (int j = 0; j < S; ++j) {
          for (int i = 0; i < S; ++i) {
            const double su = u + (i + 0.5) / S - 0.5, sv = v + (j + 0.5) / S - 0.5;
            const Eigen::Vector2d xy = ray_at(su, sv);
            sum += Shade(CastRay(scene, xy), xy.homogeneous());
          }
        }
        sum /= S * S;
        linear.at<cv::Vec3f>(v, u) = cv::Vec3f(sum.x(), sum.y(), sum.z());
      }
    }
  });
  if (options.noise_std > 0) {
    cv::Mat noise(H, W, CV_32FC3);
    cv::RNG rng(options.noise_seed);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, options.noise_std / 255.0);
    linear += noise;
  }
  linear.convertTo(frame.image, CV_8UC3, 255.0);
  return frame;
}

void RandomSceneOptions::Check() const {
  if (width <= 0 || height <= 0) throw InputError("RandomSceneOptions", "size must be positive");
  if (!(focal_min > 0 && focal_max >= focal_min)) {
    throw InputError("RandomSceneOptions", "focal range must be positive and ordered");
  }
  if (!(tip_depth_min_mm > 0 && tip_depth_max_mm >= tip_depth_min_mm)) {
    throw InputError("RandomSceneOptions", "tip depth range must be positive and ordered");
  }
  if (!(elevation_min_deg >= 0 && elevation_max_deg < 90 &&
        elevation_max_deg >= elevation_min_deg)) {
    throw InputError("RandomSceneOptions", "elevation range must be ordered within [0, 90)");
  }
  if (!(radius_mm > 0)) throw InputError("RandomSceneOptions", "radius_mm must be > 0");
  if (num_instruments < 0 || num_instruments > 3) {
    throw InputError("RandomSceneOptions", "num_instruments must be in [0, 3]");
  }
}

namespace {

// Pixel length of the shaft's projected axis inside the image, from the tip to where it leaves
// the image or comes within 5 mm of the image plane; -1 if the projection never leaves the
// image (the tool would end inside the picture).
double VisibleShaftLengthPx(const Camera& camera, const InstrumentModel& m) {
  const Eigen::Vector3d a = m.axis_direction_cam.normalized();
  Eigen::Vector2d previous = camera.ProjectToPixel(m.tip_cam);
  double length = 0;
  for (double s = 0.5;; s += 0.5) {
    const Eigen::Vector3d p = m.tip_cam + s * a;
    if (p.z() < 5) return -1;
    const Eigen::Vector2d px = camera.ProjectToPixel(p);
    if (px.x() < 0 || px.y() < 0 || px.x() > camera.width() - 1 || px.y() > camera.height() - 1) {
      return length;
    }
    length += (px - previous).norm();
    previous = px;
  }
}

}  // namespace

AnalyticScene RandomAnalyticScene(const RandomSceneOptions& options, uint64_t seed) {
  options.Check();
  std::mt19937_64 rng(seed);
  auto uniform = [&](double lo, double hi) {
    return std::uniform_real_distribution<double>(lo, hi)(rng);
  };
  AnalyticScene scene;
  CameraParams p;
  p.width = options.width;
  p.height = options.height;
  p.fx = uniform(options.focal_min, options.focal_max);
  p.fy = p.fx * uniform(0.99, 1.01);
  p.cx = (options.width - 1) / 2.0 + uniform(-8, 8);
  p.cy = (options.height - 1) / 2.0 + uniform(-8, 8);
  if (options.distortion) {
    const double k1 = uniform(options.k1_min, options.k1_max);
    p.model = DistortionModel::kPlumbBob;
    p.coeffs = {k1, 0.9 * k1 * k1, 0, 0, 0};
  }
  scene.camera = Camera(p, "random scene camera");

  double deepest_tool_z = 0;
  for (int i = 0; i < options.num_instruments; ++i) {
    for (int attempt = 0;; ++attempt) {
      ENDOSCALE_CHECK(attempt < 10000, "no valid instrument pose found");
      InstrumentModel m;
      m.shaft_radius_mm = options.radius_mm;
      m.wrist_radius_mm = 0.75 * options.radius_mm;
      m.jaw_radius_mm = 0.3 * options.radius_mm;
      m.jaw_opening_rad = uniform(0.1, 0.8);
      m.roll_rad = uniform(0, 2 * M_PI);
      const Eigen::Vector2d tip_px(uniform(0.2, 0.8) * options.width,
                                   uniform(0.2, 0.8) * options.height);
      const double tip_z = uniform(options.tip_depth_min_mm, options.tip_depth_max_mm);
      m.tip_cam = Eigen::Vector3d(scene.camera.PixelToNormalized(tip_px).homogeneous()) * tip_z;
      const double elevation =
          uniform(options.elevation_min_deg, options.elevation_max_deg) * M_PI / 180;
      const double azimuth = uniform(0, 2 * M_PI);
      m.axis_direction_cam =
          Eigen::Vector3d(std::cos(elevation) * std::cos(azimuth),
                          std::cos(elevation) * std::sin(azimuth), -std::sin(elevation));
      // The camera must be well outside the shaft, and the shaft must cross the image border
      // with enough of it in view to show both edges.
      const Eigen::Vector3d moment = m.tip_cam.cross(m.axis_direction_cam);
      if (moment.norm() < 3 * m.shaft_radius_mm) continue;
      if (VisibleShaftLengthPx(scene.camera, m) < options.min_visible_shaft_px) continue;
      const double tool_far_z = m.tip_cam.z() + (m.wrist_length_mm + m.jaw_length_mm) *
                                                    std::abs(m.axis_direction_cam.z());
      deepest_tool_z = std::max(deepest_tool_z, std::max(tool_far_z, tip_z + m.shaft_radius_mm));
      scene.instruments.push_back(m);
      break;
    }
  }

  // Tissue behind every tool: a tilted, bumpy surface whose nearest point over the image lies
  // a few millimetres behind the deepest tool part (the jaws may touch it).
  TissueModel& tissue = scene.tissue;
  tissue.slope_x = uniform(-25, 25);
  tissue.slope_y = uniform(-25, 25);
  const int num_bumps = static_cast<int>(uniform(1, 5));
  for (int b = 0; b < num_bumps; ++b) {
    tissue.bumps.push_back({uniform(-10, 10),
                            Eigen::Vector2d(uniform(-0.6, 0.6), uniform(-0.5, 0.5)),
                            uniform(0.08, 0.3)});
  }
  tissue.base_depth_mm = 1000;  // far enough that the 1 mm floor of Depth() does not act
  double min_offset = kInf;
  const Eigen::Vector2d corner_lo = scene.camera.PixelToNormalized({0, 0});
  const Eigen::Vector2d corner_hi =
      scene.camera.PixelToNormalized({options.width - 1.0, options.height - 1.0});
  for (int j = 0; j <= 20; ++j) {
    for (int i = 0; i <= 20; ++i) {
      const Eigen::Vector2d xy(corner_lo.x() + (corner_hi.x() - corner_lo.x()) * i / 20,
                               corner_lo.y() + (corner_hi.y() - corner_lo.y()) * j / 20);
      min_offset = std::min(min_offset, tissue.Depth(xy) - 1000);
    }
  }
  const double reference = options.num_instruments > 0
                               ? deepest_tool_z
                               : uniform(options.tip_depth_min_mm, options.tip_depth_max_mm);
  tissue.base_depth_mm = reference + uniform(3, 15) - min_offset;
  return scene;
}

}  // namespace endoscale
