#pragma once

#include <Eigen/Core>
#include <array>
#include <vector>

#include "endoscale/core/camera.h"
#include "endoscale/core/status.h"
#include "endoscale/geometry/line2d.h"
#include "endoscale/perception/instrument_mask.h"

namespace endoscale {

struct ShaftEdgeOptions {
  // Boundary pixels this close to the image border are the image's edge, not the shaft's.
  int border_margin_px = 2;
  // Boundary points this close to a wrist or jaw pixel belong to the junction, not an edge.
  double junction_margin_px = 3;
  // An edge must span at least this many (ideal) pixels to count as seen.
  double min_edge_length_px = 20;
  LineFitOptions line_fit;
  void Check() const;  // throws InputError naming the field
};

// The two silhouette edges of one shaft in a mask, and what the tip needs.
// Edge points are sub-pixel: the midpoint between a shaft pixel and its 4-neighbour outside
// the shaft, where the true boundary lies on average (not at the shaft pixel's centre).
struct ShaftEdges {
  // Robust line fits in ideal (undistorted) pixel coordinates, each oriented with the shaft on
  // its positive side.
  std::array<LineFit, 2> fits;
  std::array<std::vector<Eigen::Vector2d>, 2> points_ideal;
  Eigen::Vector2d centroid_px = Eigen::Vector2d::Zero();  // shaft pixels' centroid (distorted)
  Eigen::Vector2d distal_direction_px = Eigen::Vector2d::Zero();  // unit, towards the tip end
  bool distal_known = false;  // from wrist / jaw pixels, or from the one end at the border
  // Sub-pixel boundary points between the shaft and its own wrist / jaws (label masks), in
  // distorted pixels: the visible rim of the shaft's distal end.
  std::vector<Eigen::Vector2d> rim_points_px;
  bool distal_end_at_border = false;  // the distal end of the shaft runs out of the image
};

// Finds the two straight silhouette edges of the instrument's shaft: boundary points are
// split by the side of the shaft's principal axis they lie on, undistorted, and each side is
// fitted robustly (RANSAC + Tukey IRLS), which rejects the end of the shaft and mask noise.
// Leaves out points at the image border and at the shaft / wrist junction.
// Fails (kDegenerate) when only one edge is visible (or neither): too few points or too short
// a span on a side; the reason says which.
Expected<ShaftEdges> ExtractShaftEdges(const InstrumentMask& instrument, const Camera& camera,
                                       const ShaftEdgeOptions& options = {});

}  // namespace endoscale
