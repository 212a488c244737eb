#pragma once

// Whether the depth network sees an instrument's shaft tilted as its pose does: evidence about
// the pose that does not come from the mask. A mask that takes in a shadow or a highlight can
// be wrong yet self-consistent (two straight edges, an image that agrees along them) and give an
// axis tilted by 10-20 deg; the network, which never saw the mask, still sees the shaft where
// it is.

#include <vector>

#include "endoscale/core/status.h"
#include "endoscale/geometry/scale_fit.h"

namespace endoscale {

struct ShaftDepthProfileOptions {
  int min_samples_per_half = 8;  // fewer samples on either half: kInsufficientData
  void Check() const;            // throws InputError naming the field
};

// The change of log depth from the near half of a shaft's samples to its far half, as the pose
// and as the network see it. The halves are split at the median of the pose's depth z; each
// half's value is the median over its samples of
//   pose:     log z
//   network:  log D (DepthSpace::kDepth) or -log D (kInverseDepth),
// which is log z up to the map's unknown scale, so a proportional map gives the same change:
//   disagreement = network_log_change - pose_log_change  (0 when they agree).
// For a pose tilted away from the truth it is the difference of log(z_far / z_near) between the
// truth and the pose; a pose off only along the line of sight (wrong distance, right tilt) does
// not show here (the scale's outlier test sees that). An affine map's shift bends log D and
// biases the comparison: it is meant for maps proportional in their space (ScaleModel::kScale).
struct ShaftDepthProfile {
  int samples = 0;
  double pose_log_change = 0;
  double network_log_change = 0;
  double disagreement() const { return network_log_change - pose_log_change; }
};

// Compares the profile over the samples of `instrument` (ScaleSample::instrument) with a D > 0
// and z > 0. Fails (kInsufficientData) when either half has fewer than
// options.min_samples_per_half samples. Throws InputError for bad options.
Expected<ShaftDepthProfile> CompareShaftDepthProfile(const std::vector<ScaleSample>& samples,
                                                     int instrument, DepthSpace space,
                                                     const ShaftDepthProfileOptions& options = {});

}  // namespace endoscale
