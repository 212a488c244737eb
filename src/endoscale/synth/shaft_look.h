#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <random>

namespace endoscale {

// How one instrument's shaft looks under SynthLook::kSurgical: its finish, a sleeve (a band of
// another finish, as the insulating sleeves and tip covers of real instruments) and a band of
// printed marks (text or scale rings). Lengths are along the axis from the shaft's tip (mm); a
// band with end <= begin is absent. The marks cover `print_arc_rad` of the circumference,
// centred on `print_angle_rad` about the axis (turning with the instrument's roll).
struct ShaftLook {
  Eigen::Vector3d albedo = Eigen::Vector3d::Constant(0.2);  // BGR, linear
  double specular = 1.0, shininess = 60;
  double sleeve_begin_mm = 0, sleeve_end_mm = 0;
  Eigen::Vector3d sleeve_albedo = Eigen::Vector3d::Constant(0.05);
  double sleeve_specular = 0.3, sleeve_shininess = 20;
  double print_begin_mm = 0, print_end_mm = 0;
  double print_angle_rad = 0, print_arc_rad = 1.2;
  double print_cell_mm = 0.6;  // the marks' stroke: square cells of this side, on or off
  Eigen::Vector3d print_albedo = Eigen::Vector3d::Constant(0.7);
  uint32_t print_pattern = 1;  // which cells are marked; a multiple of 3: scale rings
  // Wear: the finish's albedo times (1 + wear * n), n a smooth noise in [-1, 1] whose cells are
  // wear_along_mm along the axis and wear_around_mm around it (streaks, as on brushed or worn
  // shafts). 0: a uniform finish.
  double wear = 0, wear_along_mm = 5, wear_around_mm = 0.5;
};

// A random look: a finish of black plastic (40 %), grey plastic (25 %), white or cream plastic
// (15 %) or bare metal (20 %); a sleeve of another random finish on half of the shafts, 5-25 mm
// long from 0-3 mm behind the tip; printed marks on half, 5-25 mm long from 1-15 mm behind the
// sleeve (or the tip), light on a dark finish and dark on a light one; wear of 0-0.6 on 60 %,
// in streaks of 2-12 mm along by 0.2-1.5 mm around.
ShaftLook RandomShaftLook(std::mt19937_64& rng);

struct ShaftSurface {
  Eigen::Vector3d albedo;  // BGR, linear
  double specular, shininess;
};

// The surface at point p_cam on the side of a shaft whose axis passes through tip_cam with unit
// direction axis_cam (from the tip back along the shaft; camera frame, mm), of radius
// radius_mm, rolled by roll_rad: the sleeve's finish within the sleeve's band, a printed mark's
// on a marked cell, else the shaft's finish with its wear. Marks: cells of print_cell_mm along the
// axis and around it; glyphs of 3 x 5 cells with a gap between them, or rings every third cell. The
// angle's reference (Eigen's unitOrthogonal of the axis) is not tied to the instrument, so marks
// may turn a little as the axis moves: they are texture for the segmenter, not truth.
ShaftSurface ShaftSurfaceAt(const ShaftLook& look, const Eigen::Vector3d& tip_cam,
                            const Eigen::Vector3d& axis_cam, double radius_mm, double roll_rad,
                            const Eigen::Vector3d& p_cam);

}  // namespace endoscale
