#include "endoscale/synth/shaft_look.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace endoscale {
namespace {

double Uniform(std::mt19937_64& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

// A shaft finish for SynthLook::kSurgical: black, grey or white plastic, or bare metal, in
// proportions that follow what laparoscopic and robotic instruments are mostly made of.
struct Finish {
  Eigen::Vector3d albedo;
  double specular, shininess;
};
Finish RandomFinish(std::mt19937_64& rng) {
  const double kind = Uniform(rng, 0, 1);
  auto grey = [&](double lo, double hi) {
    const double g = Uniform(rng, lo, hi);
    return Eigen::Vector3d(g * Uniform(rng, 0.95, 1.05), g, g * Uniform(rng, 0.97, 1.03));
  };
  if (kind < 0.40) return {grey(0.012, 0.05), Uniform(rng, 0.15, 0.5), Uniform(rng, 8, 30)};
  if (kind < 0.65) return {grey(0.10, 0.30), Uniform(rng, 0.3, 0.8), Uniform(rng, 15, 60)};
  if (kind < 0.80) {  // white or cream plastic
    Eigen::Vector3d a = grey(0.45, 0.75);
    a[0] *= Uniform(rng, 0.8, 1.0);
    return {a, Uniform(rng, 0.2, 0.5), Uniform(rng, 10, 30)};
  }
  return {grey(0.2, 0.5), Uniform(rng, 0.6, 1.0), Uniform(rng, 40, 120)};  // bare metal
}

uint32_t Hash(int i, int j, uint32_t seed) {
  uint32_t h = static_cast<uint32_t>(i) * 73856093u ^ static_cast<uint32_t>(j) * 19349663u ^
               seed * 83492791u;
  h ^= h >> 13;
  h *= 0x5bd1e995u;
  h ^= h >> 15;
  return h;
}

// Value noise in [-1, 1] along lattice row j: hashed lattice values, linearly interpolated in x.
// Rows are interpolated by the caller, which wraps them around the shaft.
double RowNoise(double x, int j, uint32_t seed) {
  const double fx = std::floor(x);
  const int i = static_cast<int>(fx);
  const double ax = x - fx;
  auto value = [&](int di) { return (Hash(i + di, j, seed) & 0xffff) / 32767.5 - 1; };
  return (1 - ax) * value(0) + ax * value(1);
}

}  // namespace

ShaftLook RandomShaftLook(std::mt19937_64& rng) {
  ShaftLook look;
  const Finish finish = RandomFinish(rng);
  look.albedo = finish.albedo;
  look.specular = finish.specular;
  look.shininess = finish.shininess;
  if (Uniform(rng, 0, 1) < 0.5) {  // a sleeve or tip cover near the distal end
    const Finish sleeve = RandomFinish(rng);
    look.sleeve_begin_mm = Uniform(rng, 0, 3);
    look.sleeve_end_mm = look.sleeve_begin_mm + Uniform(rng, 5, 25);
    look.sleeve_albedo = sleeve.albedo;
    look.sleeve_specular = sleeve.specular;
    look.sleeve_shininess = sleeve.shininess;
  }
  if (Uniform(rng, 0, 1) < 0.5) {  // printed marks: light on a dark finish, dark on a light one
    // Behind the sleeve, within the 20-40 mm of shaft that is mostly in view.
    look.print_begin_mm = std::max(look.sleeve_end_mm, 0.0) + Uniform(rng, 1, 15);
    look.print_end_mm = look.print_begin_mm + Uniform(rng, 5, 25);
    look.print_angle_rad = Uniform(rng, 0, 2 * M_PI);
    look.print_arc_rad = Uniform(rng, 1.2, 3.5);
    look.print_cell_mm = Uniform(rng, 0.4, 0.9);
    const double light = Uniform(rng, 0.5, 0.8), dark = Uniform(rng, 0.015, 0.05);
    look.print_albedo = Eigen::Vector3d::Constant(look.albedo.mean() < 0.3 ? light : dark);
    look.print_pattern = static_cast<uint32_t>(rng() | 1);
  }
  if (Uniform(rng, 0, 1) < 0.6) {
    look.wear = Uniform(rng, 0, 0.6);
    look.wear_along_mm = Uniform(rng, 2, 12);
    look.wear_around_mm = Uniform(rng, 0.2, 1.5);
  }
  return look;
}

ShaftSurface ShaftSurfaceAt(const ShaftLook& look, const Eigen::Vector3d& tip_cam,
                            const Eigen::Vector3d& axis_cam, double radius_mm, double roll_rad,
                            const Eigen::Vector3d& p_cam) {
  const Eigen::Vector3d d = p_cam - tip_cam;
  const double along_mm = d.dot(axis_cam);
  if (along_mm >= look.sleeve_begin_mm && along_mm < look.sleeve_end_mm)
    return {look.sleeve_albedo, look.sleeve_specular, look.sleeve_shininess};
  ShaftSurface finish{look.albedo, look.specular, look.shininess};
  const bool in_print = along_mm >= look.print_begin_mm && along_mm < look.print_end_mm;
  if (look.wear <= 0 && !in_print) return finish;  // a uniform finish: no angle needed
  const Eigen::Vector3d e1 = axis_cam.unitOrthogonal(), e2 = axis_cam.cross(e1);
  const double angle = std::atan2(d.dot(e2), d.dot(e1)) - roll_rad;
  if (look.wear > 0) {
    // Around the circumference in mm, wrapped so that the streaks close up (no seam).
    const double around = std::remainder(angle, 2 * M_PI) + M_PI;
    const double cells_around =
        std::max(1.0, std::round(2 * M_PI * radius_mm / look.wear_around_mm));
    const double y = around / (2 * M_PI) * cells_around;
    const double wrapped = y >= cells_around ? y - cells_around : y;
    const int j = static_cast<int>(std::floor(wrapped));
    const double ay = wrapped - j;
    const double x = along_mm / look.wear_along_mm;
    const uint32_t seed = look.print_pattern ^ 0x9e3779b9u;
    const double n = (1 - ay) * RowNoise(x, j, seed) +
                     ay * RowNoise(x, (j + 1) % static_cast<int>(cells_around), seed);
    finish.albedo *= std::max(0.0, 1 + look.wear * n);
  }
  if (!in_print) return finish;
  const double offset = std::remainder(angle - look.print_angle_rad, 2 * M_PI);
  if (std::abs(offset) > look.print_arc_rad / 2) return finish;
  const int i = static_cast<int>(std::floor((along_mm - look.print_begin_mm) / look.print_cell_mm));
  const double arc_mm = (offset + look.print_arc_rad / 2) * radius_mm;
  const int j = static_cast<int>(std::floor(arc_mm / look.print_cell_mm));
  bool marked;
  if (look.print_pattern % 3 == 0) {
    marked = i % 3 == 0;
  } else {  // a glyph cell: 3 of every 4 cells along, 5 of every 6 around, half of them on
    marked = i % 4 != 3 && j % 6 != 5 && (Hash(i, j % 6, look.print_pattern) & 1u);
  }
  return marked ? ShaftSurface{look.print_albedo, 0.3 * look.specular, look.shininess} : finish;
}

}  // namespace endoscale
