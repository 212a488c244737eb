#pragma once

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>
#include <random>
#include <vector>

#include "endoscale/synth/mesh.h"

namespace endoscale {

// The wall of a body cavity around the world origin (mm), seen from inside: a star-shaped
// surface whose radius along the unit direction d is
//   r(d) = e(d) * (1 + sum_k A_k sin(w_k (c_k . d) + p_k) - sum_j F_j cos^8(v_j (f_j . d) + q_j))
// with e(d) the radius of an ellipsoid of semi-axes `radii`: gentle undulations (the A terms)
// and folds, narrow ridges where the wall bulges into the cavity (the F terms).
// Directions are parametrised by (u, v) in [0, 1]^2, the texture coordinates:
//   phi = 2 pi u (longitude about the world y axis; u = 0.5 faces +z), theta = pi v (from +y).
struct CavityModel {
  struct Wave {
    Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();
    double frequency = 1, phase = 0, amplitude = 0;
  };
  // A tubular structure lying on the wall (a vessel, a loop of bowel): along an arc of the great
  // circle with pole `pole`, centred on the direction `centre` (orthogonal to the pole) and
  // `half_length` rad long either way, meandering off the circle by
  //   m(a) = meander_amplitude * sin(meander_frequency * a + meander_phase)
  // at the angle a along it. At angular offset o from the meandering line and e = the angle
  // past either end, with r^2 = ((o - m) / half_width)^2 + (e / half_width)^2, the wall bulges
  // into the cavity by the relative amount height * (1 - r^2)^2 (r < 1): a rounded tube whose
  // flanks meet the wall with zero slope, so that the wall's mesh follows it within its
  // tessellation error, and whose ends are rounded.
  struct Tube {
    Eigen::Vector3d pole = Eigen::Vector3d::UnitY(), centre = Eigen::Vector3d::UnitZ();
    double half_length = 0.5, half_width = 0.1, height = 0.1;  // rad, rad, relative
    double meander_amplitude = 0, meander_frequency = 1, meander_phase = 0;
    // (1 - r^2)^2 at the unit direction d: 1 on the tube's crest, 0 off the tube.
    double Profile(const Eigen::Vector3d& unit_direction) const;
  };
  Eigen::Vector3d radii = Eigen::Vector3d(70, 60, 90);
  std::vector<Wave> undulations, folds;
  std::vector<Tube> tubes;  // where tubes overlap, the higher one counts

  struct TubeHit {
    int index = -1;     // the highest tube at the direction, -1 where none
    double relief = 0;  // its height * Profile there (what Radius subtracts)
  };
  TubeHit HighestTube(const Eigen::Vector3d& unit_direction) const;

  double Radius(const Eigen::Vector3d& unit_direction) const;
  static Eigen::Vector3d Direction(double u, double v);
  Eigen::Vector3d SurfacePoint(double u, double v) const {
    return Radius(Direction(u, v)) * Direction(u, v);
  }
  // Distance t > 0 along origin + t * unit_direction to the wall, found by bisection on the
  // analytic surface (not the mesh, which is within its tessellation error of it), for an
  // origin inside the cavity. Used to place instruments near the wall.
  double DistanceToWall(const Eigen::Vector3d& origin, const Eigen::Vector3d& unit_direction) const;
};

// A random cavity: semi-axes in [55, 75] x [45, 65] x [70, 100] mm, 3-5 undulations of up to 6 %,
// 2-5 folds of up to 12 %.
CavityModel RandomCavity(std::mt19937_64& rng);

// Adds 0 to max_tubes (uniformly) random tubes to the cavity, each of radius 4-12 mm at the
// wall (vessels to loops of bowel), flattened to 50-90 % of it, 0.3-1.2 rad long either way from
// its centre, meandering by up to its own width. Throws InputError if max_tubes is not in [0, 8].
void AddRandomTubes(std::mt19937_64& rng, int max_tubes, CavityModel& cavity);

// The wall as a mesh of `rings` x `segments` quads (texture coordinates per vertex; the seam at
// u = 0 / 1 is duplicated so that they are continuous), normals pointing into the cavity.
TriangleMesh CavityMesh(const CavityModel& cavity, int rings, int segments);

// Wet-tissue texture over (u, v), CV_8UC4: the albedo (B, G, R, linear, x 255) of red-pink
// tissue with multi-scale colour variation, yellowish patches and branching blood vessels; and
// (A) a fine bump height field whose gradient makes the highlights glint. Eight bits a channel
// keep the texture (8 MB at 2048 x 1024) in cache: sampling it is most of the shading time.
struct TissueTexture {
  cv::Mat texels;
};
//
// With `extra_rng` (SynthLook::kSurgical; drawn from it, so that the base texture stays what
// `rng` alone gives): large dark lobes of a red-brown organ (liver), covering
// 0-45 % of the wall with soft rims, and 0-6 pools and smears of blood (deep, saturated red).
// Also from `extra_rng`, on 70 % of the walls: deposits of fat, yellow and lobulated (bright
// lobules with darker septa between them), covering up to 30 % of the wall, under the organ
// and the blood.
TissueTexture RandomTissueTexture(std::mt19937_64& rng, int width = 2048, int height = 1024,
                                  std::mt19937_64* extra_rng = nullptr);

// Paints the cavity's tubes into the texture (which must cover the wall's (u, v) as
// CavityModel::Direction parametrises it): each tube a colour of its own, a vein's dark
// blue-purple or a bowel's pale salmon, blending in over its flanks, smoother (fewer bumps)
// than the wall. Draws each tube's colour from rng.
void PaintTubes(const CavityModel& cavity, std::mt19937_64& rng, TissueTexture& texture);

}  // namespace endoscale
