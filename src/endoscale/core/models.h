#pragma once

#include <string>

namespace endoscale {

// Where the shipped models (models/ in the source tree, with their model cards) are found at
// run time, in this order: $ENDOSCALE_MODELS_DIR, the installed share/endoscale/models, the
// source tree's models/. Returns the path of `name` (a file or a folder) in the first of them
// that has it, or an empty string when none has.
std::string ShippedModelPath(const std::string& name);

// The shipped Monodepth2 depth model (a folder with encoder.pth and depth.pth), trained by
// `endoscale train depth` on synthetic scenes; empty when it is not found.
inline std::string ShippedDepthWeights() { return ShippedModelPath("monodepth2_synth"); }

}  // namespace endoscale
