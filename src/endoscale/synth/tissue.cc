#include "endoscale/synth/tissue.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

double Uniform(std::mt19937_64& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

Eigen::Vector3d RandomUnitVector(std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  Eigen::Vector3d v(normal(rng), normal(rng), normal(rng));
  return v.normalized();
}

// Smooth random field in [-1, 1]-ish: white noise on a coarse grid, enlarged bicubically.
cv::Mat SmoothNoise(std::mt19937_64& rng, int width, int height, int cells_x) {
  const int cells_y = std::max(2, cells_x * height / width);
  cv::Mat coarse(cells_y + 3, cells_x + 3, CV_32F);
  std::uniform_real_distribution<float> uniform(-1.f, 1.f);
  for (int y = 0; y < coarse.rows; ++y) {
    for (int x = 0; x < coarse.cols; ++x) coarse.at<float>(y, x) = uniform(rng);
  }
  cv::Mat fine;
  cv::resize(coarse, fine, cv::Size(width, height), 0, 0, cv::INTER_CUBIC);
  return fine;
}

// Sum of octaves of SmoothNoise, amplitude halving as the frequency doubles.
cv::Mat FractalNoise(std::mt19937_64& rng, int width, int height, int base_cells, int octaves) {
  cv::Mat sum = cv::Mat::zeros(height, width, CV_32F);
  float amplitude = 1.f, total = 0.f;
  for (int o = 0, cells = base_cells; o < octaves; ++o, cells *= 2) {
    sum += amplitude * SmoothNoise(rng, width, height, cells);
    total += amplitude;
    amplitude *= 0.5f;
  }
  return sum / total;
}

// Branching random walks drawn into a mask (1 on vessels), thick trunks and thin branches.
void DrawVessels(std::mt19937_64& rng, cv::Mat& mask, int count) {
  struct Walker {
    cv::Point2d p;
    double heading, width;
    int steps;
  };
  std::vector<Walker> walkers;
  for (int i = 0; i < count; ++i) {
    walkers.push_back({{Uniform(rng, 0, mask.cols), Uniform(rng, 0, mask.rows)},
                       Uniform(rng, 0, 2 * M_PI),
                       Uniform(rng, 2.0, 7.0),
                       static_cast<int>(Uniform(rng, 40, 160))});
  }
  while (!walkers.empty()) {
    Walker w = walkers.back();
    walkers.pop_back();
    for (int s = 0; s < w.steps && w.width >= 0.8; ++s) {
      w.heading += Uniform(rng, -0.35, 0.35);
      const cv::Point2d next = w.p + 4.0 * cv::Point2d(std::cos(w.heading), std::sin(w.heading));
      cv::line(mask, w.p, next, cv::Scalar(1.0), static_cast<int>(std::lround(w.width)),
               cv::LINE_AA);
      w.p = next;
      w.width *= 0.993;
      if (Uniform(rng, 0, 1) < 0.03 && walkers.size() < 400) {
        walkers.push_back({w.p, w.heading + Uniform(rng, -1.2, 1.2), w.width * 0.6,
                           static_cast<int>(w.steps * 0.6)});
      }
    }
  }
}

// Dark organ lobes and blood over the wall (RandomTissueTexture's organs_and_blood): weights in
// [0, 1] per texel and the colours they blend towards.
struct OrgansAndBlood {
  cv::Mat organ, blood, fat;  // CV_32F
  cv::Mat fat_shade;          // CV_32F: the lobules' brightness, 0.7-1.1 (darker on the septa)
  cv::Vec3f organ_colour, blood_colour, fat_colour;
};

// 1 where `field` is well above its (1 - coverage) quantile, 0 well below, a smoothstep over a
// rim of `rim` field units between; all 0 for a coverage under 1 %.
cv::Mat SoftMaskAbove(const cv::Mat& field, double coverage, float rim) {
  cv::Mat mask = cv::Mat::zeros(field.size(), CV_32F);
  if (coverage <= 0.01) return mask;
  std::vector<float> values(field.begin<float>(), field.end<float>());
  const size_t k = static_cast<size_t>((1.0 - coverage) * (values.size() - 1));
  std::nth_element(values.begin(), values.begin() + k, values.end());
  const float threshold = values[k];
  for (int y = 0; y < field.rows; ++y) {
    for (int x = 0; x < field.cols; ++x) {
      const float t = std::clamp((field.at<float>(y, x) - threshold) / rim + 0.5f, 0.f, 1.f);
      mask.at<float>(y, x) = t * t * (3 - 2 * t);
    }
  }
  return mask;
}

// Fat deposits: where a coarse field is above its quantile (70 % of walls, up to 30 % of the
// wall), lobulated by a fine field whose zero crossings are the darker septa.
void DrawFat(std::mt19937_64& rng, int width, int height, OrgansAndBlood& out) {
  out.fat_colour = cv::Vec3f(static_cast<float>(Uniform(rng, 0.20, 0.35)),
                             static_cast<float>(Uniform(rng, 0.50, 0.72)),
                             static_cast<float>(Uniform(rng, 0.75, 0.95)));
  const double coverage = Uniform(rng, 0, 1) < 0.7 ? Uniform(rng, 0.03, 0.30) : 0.0;
  out.fat = SoftMaskAbove(FractalNoise(rng, width, height, 8, 3), coverage, 0.05f);
  const cv::Mat lobules = FractalNoise(rng, width, height, 160, 2);
  out.fat_shade.create(height, width, CV_32F);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const float t = std::min(1.f, std::abs(lobules.at<float>(y, x)) / 0.25f);
      out.fat_shade.at<float>(y, x) = 0.7f + 0.4f * t * t * (3 - 2 * t);
    }
  }
}

OrgansAndBlood RandomOrgansAndBlood(std::mt19937_64& rng, int width, int height) {
  OrgansAndBlood out;
  // A liver's red-brown, much darker than the surrounding tissue (BGR, linear).
  out.organ_colour = cv::Vec3f(static_cast<float>(Uniform(rng, 0.004, 0.015)),
                               static_cast<float>(Uniform(rng, 0.006, 0.02)),
                               static_cast<float>(Uniform(rng, 0.08, 0.25)));
  out.blood_colour = cv::Vec3f(static_cast<float>(Uniform(rng, 0.002, 0.008)),
                               static_cast<float>(Uniform(rng, 0.002, 0.008)),
                               static_cast<float>(Uniform(rng, 0.12, 0.30)));
  // Lobes: where a coarse noise field is above its (1 - coverage) quantile, with a soft rim.
  const cv::Mat field = FractalNoise(rng, width, height, 4, 3);
  out.organ = SoftMaskAbove(field, Uniform(rng, 0.0, 0.45), 0.06f);
  // Blood: pools and smears (filled ellipses), their edges blurred, their density uneven.
  out.blood = cv::Mat::zeros(height, width, CV_32F);
  const int pools = static_cast<int>(Uniform(rng, 0, 7));
  for (int i = 0; i < pools; ++i) {
    const cv::Point centre(static_cast<int>(Uniform(rng, 0, width)),
                           static_cast<int>(Uniform(rng, 0, height)));
    const cv::Size axes(static_cast<int>(Uniform(rng, 8, 90)),
                        static_cast<int>(Uniform(rng, 4, 40)));
    cv::ellipse(out.blood, centre, axes, Uniform(rng, 0, 180), 0, 360, cv::Scalar(1), cv::FILLED,
                cv::LINE_AA);
  }
  cv::GaussianBlur(out.blood, out.blood, cv::Size(0, 0), 4.0);
  const cv::Mat density = FractalNoise(rng, width, height, 48, 2);
  out.blood = out.blood.mul(0.75 + 0.25 * density);
  DrawFat(rng, width, height, out);  // drawn last: organs and blood stay what they were
  return out;
}

}  // namespace

double CavityModel::Tube::Profile(const Eigen::Vector3d& d) const {
  // Cheap rejection: farther from the great circle than the meander and the width reach.
  const double reach = meander_amplitude + half_width;
  if (reach < M_PI / 2 && std::abs(pole.dot(d)) >= std::sin(reach)) return 0;
  const double offset = std::asin(std::clamp(pole.dot(d), -1.0, 1.0));
  const double along = std::atan2(pole.cross(centre).dot(d), centre.dot(d));
  const double past_end = std::max(0.0, std::abs(along) - half_length);
  if (past_end >= half_width) return 0;
  const double off_line =
      offset - meander_amplitude * std::sin(meander_frequency * along + meander_phase);
  const double r2 = (off_line * off_line + past_end * past_end) / (half_width * half_width);
  return r2 >= 1 ? 0 : (1 - r2) * (1 - r2);
}

double CavityModel::Radius(const Eigen::Vector3d& d) const {
  const double ellipsoid = 1.0 / d.cwiseQuotient(radii).norm();
  double relief = 1.0;
  for (const Wave& w : undulations) {
    relief += w.amplitude * std::sin(w.frequency * w.direction.dot(d) + w.phase);
  }
  for (const Wave& f : folds) {
    const double c = std::cos(f.frequency * f.direction.dot(d) + f.phase);
    const double c2 = c * c;
    relief -= f.amplitude * c2 * c2 * c2 * c2;
  }
  return ellipsoid * (relief - HighestTube(d).relief);
}

CavityModel::TubeHit CavityModel::HighestTube(const Eigen::Vector3d& d) const {
  TubeHit hit;
  for (size_t k = 0; k < tubes.size(); ++k) {
    const double relief = tubes[k].height * tubes[k].Profile(d);
    if (relief > hit.relief) hit = {static_cast<int>(k), relief};
  }
  return hit;
}

Eigen::Vector3d CavityModel::Direction(double u, double v) {
  const double phi = 2 * M_PI * u, theta = M_PI * v;
  return {-std::sin(theta) * std::sin(phi), std::cos(theta), -std::sin(theta) * std::cos(phi)};
}

double CavityModel::DistanceToWall(const Eigen::Vector3d& origin,
                                   const Eigen::Vector3d& direction) const {
  // Inside where |p| < r(p / |p|). March until outside, then bisect.
  auto outside = [&](double t) {
    const Eigen::Vector3d p = origin + t * direction;
    const double n = p.norm();
    return n > 1e-9 && n >= Radius(p / n);
  };
  ENDOSCALE_CHECK(!outside(0), "DistanceToWall: the origin is outside the cavity");
  double lo = 0, hi = 1;
  while (!outside(hi)) {
    lo = hi;
    hi += 1;
    ENDOSCALE_CHECK(hi < 1e4, "DistanceToWall: no wall within 10 m");
  }
  for (int i = 0; i < 40; ++i) {
    const double mid = 0.5 * (lo + hi);
    (outside(mid) ? hi : lo) = mid;
  }
  return 0.5 * (lo + hi);
}

CavityModel RandomCavity(std::mt19937_64& rng) {
  CavityModel c;
  c.radii = {Uniform(rng, 55, 75), Uniform(rng, 45, 65), Uniform(rng, 70, 100)};
  const int undulations = static_cast<int>(Uniform(rng, 3, 6));
  for (int k = 0; k < undulations; ++k) {
    c.undulations.push_back({RandomUnitVector(rng), Uniform(rng, 2, 7), Uniform(rng, 0, 2 * M_PI),
                             Uniform(rng, 0.01, 0.06)});
  }
  const int folds = static_cast<int>(Uniform(rng, 2, 6));
  for (int k = 0; k < folds; ++k) {
    c.folds.push_back({RandomUnitVector(rng), Uniform(rng, 1.5, 4), Uniform(rng, 0, 2 * M_PI),
                       Uniform(rng, 0.04, 0.12)});
  }
  return c;
}

void AddRandomTubes(std::mt19937_64& rng, int max_tubes, CavityModel& cavity) {
  if (max_tubes < 0 || max_tubes > 8) {
    throw InputError("max_tubes", std::to_string(max_tubes) + ": must be in [0, 8]");
  }
  const int count = std::uniform_int_distribution<int>(0, max_tubes)(rng);
  const double wall_mm = cavity.radii.mean();
  for (int k = 0; k < count; ++k) {
    CavityModel::Tube t;
    t.pole = RandomUnitVector(rng);
    const Eigen::Vector3d c = RandomUnitVector(rng);
    t.centre = (c - c.dot(t.pole) * t.pole).normalized();
    t.half_length = Uniform(rng, 0.3, 1.2);
    t.half_width = Uniform(rng, 4, 12) / wall_mm;
    t.height = t.half_width * Uniform(rng, 0.5, 0.9);
    t.meander_amplitude = Uniform(rng, 0, 1) * t.half_width;
    t.meander_frequency = Uniform(rng, 2, 6);
    t.meander_phase = Uniform(rng, 0, 2 * M_PI);
    cavity.tubes.push_back(t);
  }
}

TriangleMesh CavityMesh(const CavityModel& cavity, int rings, int segments) {
  ENDOSCALE_CHECK(rings >= 4 && segments >= 8, "CavityMesh: too coarse");
  TriangleMesh mesh;
  for (int i = 0; i <= rings; ++i) {
    for (int j = 0; j <= segments; ++j) {
      const double u = static_cast<double>(j) / segments, v = static_cast<double>(i) / rings;
      mesh.vertices.push_back(cavity.SurfacePoint(u, v).cast<float>());
      mesh.texcoords.emplace_back(static_cast<float>(u), static_cast<float>(v));
    }
  }
  const int row = segments + 1;
  for (int i = 0; i < rings; ++i) {
    for (int j = 0; j < segments; ++j) {
      const int a = i * row + j, b = a + 1, c = a + row, d = c + 1;
      mesh.triangles.emplace_back(a, c, b);
      mesh.triangles.emplace_back(b, c, d);
    }
  }
  ComputeVertexNormals(mesh);
  // The seam's duplicated vertices got half the neighbourhood each: share their sums; then
  // orient every normal into the cavity (towards the origin).
  for (int i = 0; i <= rings; ++i) {
    const Eigen::Vector3f n =
        (mesh.normals[i * row] + mesh.normals[i * row + segments]).normalized();
    mesh.normals[i * row] = mesh.normals[i * row + segments] = n;
  }
  for (size_t k = 0; k < mesh.vertices.size(); ++k) {
    if (mesh.normals[k].dot(mesh.vertices[k]) > 0) mesh.normals[k] = -mesh.normals[k];
  }
  mesh.Check("cavity");
  return mesh;
}

TissueTexture RandomTissueTexture(std::mt19937_64& rng, int width, int height,
                                  std::mt19937_64* extra_rng) {
  ENDOSCALE_CHECK(width >= 64 && height >= 32, "RandomTissueTexture: too small");
  // Base colour (BGR, linear): red to pink, varied per sequence.
  const cv::Vec3f base(static_cast<float>(Uniform(rng, 0.08, 0.28)),
                       static_cast<float>(Uniform(rng, 0.08, 0.26)),
                       static_cast<float>(Uniform(rng, 0.65, 0.95)));
  const cv::Mat brightness = FractalNoise(rng, width, height, 12, 5);
  const cv::Mat fat = FractalNoise(rng, width, height, 6, 3);
  const cv::Mat redness = FractalNoise(rng, width, height, 24, 3);
  cv::Mat vessels = cv::Mat::zeros(height, width, CV_32F);
  DrawVessels(rng, vessels, static_cast<int>(Uniform(rng, 20, 70)));
  cv::GaussianBlur(vessels, vessels, cv::Size(0, 0), 1.2);
  const float vessel_strength = static_cast<float>(Uniform(rng, 0.35, 0.75));
  const float fat_amount = static_cast<float>(Uniform(rng, 0.0, 0.6));

  cv::Mat bumps = FractalNoise(rng, width, height, 96, 3);
  bumps += 0.6 * vessels;  // vessels stand slightly proud of the surface
  const OrgansAndBlood extra =
      extra_rng ? RandomOrgansAndBlood(*extra_rng, width, height) : OrgansAndBlood{};
  TissueTexture texture;
  texture.texels.create(height, width, CV_8UC4);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const float b = 1.f + 0.18f * brightness.at<float>(y, x);
      const float yellow = std::max(0.f, fat.at<float>(y, x) - 0.3f) * fat_amount * 2.f;
      const float red = 0.08f * redness.at<float>(y, x);
      cv::Vec3f c(base[0] * b, (base[1] + 0.35f * yellow) * b, (base[2] + red) * b);
      // Vessels absorb green and blue more than red: darker, deeper red.
      const float v = std::min(1.f, vessels.at<float>(y, x)) * vessel_strength;
      c = cv::Vec3f(c[0] * (1.f - 0.7f * v), c[1] * (1.f - 0.85f * v), c[2] * (1.f - 0.25f * v));
      float smooth = 1.f;  // blood pools are smoother than tissue
      float lumps = 0;     // fat's lobules stand proud of the septa
      if (extra_rng) {
        const float organ = extra.organ.at<float>(y, x), blood = extra.blood.at<float>(y, x);
        const float fat = extra.fat.at<float>(y, x), shade = extra.fat_shade.at<float>(y, x);
        c = c * (1.f - fat) + extra.fat_colour * (fat * shade * b);
        lumps = fat * (shade - 0.9f);
        c = c * (1.f - organ) + extra.organ_colour * (organ * b);
        c = c * (1.f - blood) + extra.blood_colour * blood;
        smooth = 1.f - 0.8f * blood;
      }
      const float h = 0.5f + 0.4f * smooth * bumps.at<float>(y, x) + 0.5f * lumps;
      texture.texels.at<cv::Vec4b>(y, x) =
          cv::Vec4b(cv::saturate_cast<uint8_t>(255 * c[0]), cv::saturate_cast<uint8_t>(255 * c[1]),
                    cv::saturate_cast<uint8_t>(255 * c[2]), cv::saturate_cast<uint8_t>(255 * h));
    }
  }
  return texture;
}

void PaintTubes(const CavityModel& cavity, std::mt19937_64& rng, TissueTexture& texture) {
  cv::Mat& texels = texture.texels;
  ENDOSCALE_CHECK(texels.type() == CV_8UC4 && !texels.empty(), "PaintTubes: not a tissue texture");
  if (cavity.tubes.empty()) return;
  std::vector<cv::Vec3f> colours;  // BGR, linear
  for (size_t k = 0; k < cavity.tubes.size(); ++k) {
    const bool vein = Uniform(rng, 0, 1) < 0.5;
    colours.push_back(vein ? cv::Vec3f(static_cast<float>(Uniform(rng, 0.12, 0.30)),
                                       static_cast<float>(Uniform(rng, 0.03, 0.08)),
                                       static_cast<float>(Uniform(rng, 0.10, 0.25)))
                           : cv::Vec3f(static_cast<float>(Uniform(rng, 0.25, 0.40)),
                                       static_cast<float>(Uniform(rng, 0.30, 0.45)),
                                       static_cast<float>(Uniform(rng, 0.75, 0.95))));
  }
  for (int y = 0; y < texels.rows; ++y) {
    const double v = (y + 0.5) / texels.rows;
    for (int x = 0; x < texels.cols; ++x) {
      const CavityModel::TubeHit hit =
          cavity.HighestTube(CavityModel::Direction((x + 0.5) / texels.cols, v));
      if (hit.index < 0) continue;
      const int which = hit.index;
      // Opaque over most of the tube, blending into the wall over its outermost flanks.
      const double p = hit.relief / cavity.tubes[which].height;
      const float w = static_cast<float>(std::min(1.0, 4 * p));
      cv::Vec4b& t = texels.at<cv::Vec4b>(y, x);
      for (int ch = 0; ch < 3; ++ch) {
        t[ch] = cv::saturate_cast<uint8_t>(t[ch] * (1 - w) + 255 * colours[which][ch] * w);
      }
      t[3] = cv::saturate_cast<uint8_t>(128 + (t[3] - 128) * (1 - 0.7f * w));
    }
  }
}

}  // namespace endoscale
