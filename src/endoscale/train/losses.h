#pragma once

// The losses of self-supervised monocular depth training as Monodepth2 defines them (Godard
// et al., "Digging Into Self-Supervised Monocular Depth Estimation", ICCV 2019), on ATen
// tensors with autograd. Images are (B, 3, H, W) in [0, 1]; depths and disparities (B, 1, H, W);
// intrinsics K (B, 4, 4) in pixels of the (H, W) maps; poses (B, 4, 4) cam_source_from_cam_target.

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <vector>

namespace endoscale::train {

// Structural dissimilarity per pixel, (1 - SSIM) / 2 clamped to [0, 1], with 3x3 mean
// windows over reflection-padded images and C1 = 0.01^2, C2 = 0.03^2:
//   SSIM = (2 mu_x mu_y + C1)(2 s_xy + C2) / ((mu_x^2 + mu_y^2 + C1)(s_x + s_y + C2)).
// Same shape as the inputs (per channel).
at::Tensor SsimDissimilarity(const at::Tensor& x, const at::Tensor& y);

// Photometric error per pixel, (B, 1, H, W): 0.85 mean_c SsimDissimilarity + 0.15 mean_c |x - y|.
at::Tensor PhotometricError(const at::Tensor& predicted, const at::Tensor& target);

// Edge-aware smoothness of a disparity (B, 1, H, W), weighted by the image's gradients:
//   mean(|d_x disp| exp(-mean_c |d_x img|)) + mean(|d_y disp| exp(-mean_c |d_y img|)),
// on the disparity divided by its per-image mean (Monodepth2 normalises it so that the term
// cannot be lowered by shrinking the disparity). A scalar.
at::Tensor EdgeAwareSmoothness(const at::Tensor& disparity, const at::Tensor& image);

// Rotation (B, 4, 4) from axis-angle vectors (B, 1, 3): Rodrigues' formula, angle = |v|.
at::Tensor RotationFromAxisAngle(const at::Tensor& axis_angle);

// The pose network's output as a transform (B, 4, 4): M = T(t) R(axis_angle), or with `invert`
// its inverse R^T T(-t) (the pose of the frame before the target is predicted from the pair in
// time order and inverted).
at::Tensor TransformFromParameters(const at::Tensor& axis_angle, const at::Tensor& translation,
                                   bool invert);

// A motion's parameters (axis-angle, translation: tensors of any shape (..., 3)) as seen in
// images flipped horizontally, with cx mirrored to W - 1 - cx: a camera point (x, y, z) is
// (-x, y, z) in the mirrored camera, so M = [R | t] becomes F M F with F = diag(-1, 1, 1), whose
// axis-angle is (a_x, -a_y, -a_z) and translation (-t_x, t_y, t_z).
struct MotionParameters {
  at::Tensor axis_angle, translation;
};
MotionParameters MirroredHorizontally(const MotionParameters& motion);

// Samples `source` (B, C, H, W) where the target's pixels land in the source camera:
//   p_target = depth K^-1 (u, v, 1),  p_source = cam_source_from_cam_target p_target,
//   (u', v') = project(K p_source),
// bilinearly, with the grid normalised as u' / (W - 1) * 2 - 1 (align_corners) and border
// padding. Returns the warped image (B, C, H, W).
at::Tensor WarpToTarget(const at::Tensor& source, const at::Tensor& target_depth,
                        const at::Tensor& K, const at::Tensor& cam_source_from_cam_target);

// Per-pixel minimum reprojection with auto-masking: the minimum over sources of
// PhotometricError(warped_s, target) and, for auto-masking, of PhotometricError(source_s,
// target) plus noise of std `identity_noise` (breaks ties, as in Monodepth2; 0 for tests).
// Pixels where an unwarped source is best are static (or moving with the camera) and are
// left out by taking that minimum. Returns the per-pixel loss (B, 1, H, W) and the mask of
// pixels where a warped source won (B, 1, H, W, bool).
struct MinReprojection {
  at::Tensor loss;
  at::Tensor warped_wins;
};
MinReprojection MinimumReprojection(const at::Tensor& target,
                                    const std::vector<at::Tensor>& sources,
                                    const std::vector<at::Tensor>& warped,
                                    double identity_noise = 1e-5);

// The photometric term of a per-pixel loss (B, 1, H, W): its mean over all pixels, or, with
// part labels (B, 1, H, W, uint8; 0 = tissue), over the tissue pixels of the batch alone (0 when
// the batch has none). Instruments move on their own and the warps assume a rigid scene, so
// their pixels would teach the depth network a wrong geometry.
at::Tensor PhotometricTerm(const at::Tensor& per_pixel_loss, const at::Tensor& labels = {});

// A mask (..., H, W, bool) eroded by `pixels` px as cv::erode does with OpenCV's elliptical
// element of side 2 pixels + 1 (the pipeline's and the validation's erosion); outside the image
// counts as inside.
at::Tensor ErodedMask(const at::Tensor& mask, int pixels);

// How far a depth map puts the instrument's shaft from its tissue, against the ground truth:
// per image (depth, gt: (B, 1, H, W), gt in mm, 0 = unknown; labels (B, 1, H, W, uint8), 1 =
// shaft, 0 = tissue) over the pixels with 0 < gt <= max_gt of each region eroded by 2 px,
//   | iqm_shaft d - iqm_tissue d |,  d = ln depth - ln gt,
// iqm the interquartile mean (of the middle half of the values), averaged over the images with
// at least `min_pixels` of each; undefined when none. Blind to the map's scale. The silhouettes'
// pixels are left out because there the map's depth is smooth and the truth steps: they measure
// the edge, not the shaft's level (the pipeline's scale samples leave them out too). Robust as
// the pipeline's scale fit and the validation's median (ShaftToTissueLogBias,
// metrics/depth_metrics.h) are: with plain means a fine-tuning lined up the shaft's mean with
// the tissue's while the medians drifted apart (docs/results.md). Not the median itself, whose
// gradient reaches one pixel: the middle half's all get one.
at::Tensor ShaftToTissueLoss(const at::Tensor& depth, const at::Tensor& gt,
                             const at::Tensor& labels, double max_gt, int min_pixels = 50);

}  // namespace endoscale::train
