#pragma once

#include <memory>

#include "endoscale/synth/analytic_scene.h"
#include "endoscale/synth/synth_sequence.h"

namespace endoscale {

struct EndoscopeRenderOptions {
  int threads = 0;           // 0: all cores
  bool render_image = true;  // false: only depth, labels and instance ids
  bool noise = true;         // sensor noise (seeded by the sequence's seed and the frame)
  void Check() const;
};

// Renders frames of a SynthSequence with Embree 3 (Debian's libembree-dev): the cavity wall and
// the instruments' wrist (SurRoL's PSM clevis mesh plus the pitch link) and jaws (PSM meshes) are
// triangle meshes in Embree scenes, instanced per frame with the camera's and instruments'
// poses; the shafts are intersected in closed form in double precision (ray_cylinder.h), so
// that their depth is exactly the cylinder's of the recorded pose.
//
// Every pixel's ray goes through its distorted pixel centre (the camera's distortion); depth is
// z in mm of the first surface, labels are PartLabel, instance ids are instrument id + 1.
// Outside the field stop (when the appearance has one) nothing is seen: depth 0, label 0.
// The image: light at the camera with inverse-square fall-off, Lambert + Blinn-Phong (tissue
// texture, bumps, metal; under SynthLook::kSurgical each shaft's finish, sleeve and printed
// marks, ShaftLook), smoke, vignetting, optics blur, gamma, read and shot noise; motion
// blur averages sub-frames. Deterministic for a sequence and frame, whatever the thread count.
class EndoscopeRenderer {
 public:
  explicit EndoscopeRenderer(const SynthSequence& sequence,
                             const EndoscopeRenderOptions& options = {});
  ~EndoscopeRenderer();
  EndoscopeRenderer(const EndoscopeRenderer&) = delete;
  EndoscopeRenderer& operator=(const EndoscopeRenderer&) = delete;

  RenderedFrame Render(int frame) const;

  // Each pixel's undistorted normalised ray (x, y), CV_64FC2: the rays Render casts.
  const cv::Mat& rays() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace endoscale
