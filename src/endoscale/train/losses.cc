#include "endoscale/train/losses.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <opencv2/imgproc.hpp>

#include "endoscale/core/errors.h"

namespace endoscale::train {
namespace {

at::Tensor ReflectPad1(const at::Tensor& x) { return at::reflection_pad2d(x, {1, 1, 1, 1}); }

at::Tensor Mean3x3(const at::Tensor& x) { return at::avg_pool2d(x, {3, 3}, {1, 1}); }

void CheckImagePair(const at::Tensor& a, const at::Tensor& b, const char* what) {
  ENDOSCALE_CHECK(a.dim() == 4 && a.sizes() == b.sizes(),
                  what << ": expected two (B, C, H, W) tensors of one shape, got " << a.sizes()
                       << " and " << b.sizes());
}

}  // namespace

at::Tensor SsimDissimilarity(const at::Tensor& x_in, const at::Tensor& y_in) {
  CheckImagePair(x_in, y_in, "SsimDissimilarity");
  constexpr double C1 = 0.01 * 0.01, C2 = 0.03 * 0.03;
  const at::Tensor x = ReflectPad1(x_in), y = ReflectPad1(y_in);
  const at::Tensor mu_x = Mean3x3(x), mu_y = Mean3x3(y);
  const at::Tensor sigma_x = Mean3x3(x * x) - mu_x * mu_x;
  const at::Tensor sigma_y = Mean3x3(y * y) - mu_y * mu_y;
  const at::Tensor sigma_xy = Mean3x3(x * y) - mu_x * mu_y;
  const at::Tensor n = (2 * mu_x * mu_y + C1) * (2 * sigma_xy + C2);
  const at::Tensor d = (mu_x * mu_x + mu_y * mu_y + C1) * (sigma_x + sigma_y + C2);
  return at::clamp((1 - n / d) / 2, 0, 1);
}

at::Tensor PhotometricError(const at::Tensor& predicted, const at::Tensor& target) {
  CheckImagePair(predicted, target, "PhotometricError");
  const at::Tensor l1 = (target - predicted).abs().mean(1, true);
  const at::Tensor ssim = SsimDissimilarity(predicted, target).mean(1, true);
  return 0.85 * ssim + 0.15 * l1;
}

at::Tensor EdgeAwareSmoothness(const at::Tensor& disparity, const at::Tensor& image) {
  ENDOSCALE_CHECK(
      disparity.dim() == 4 && disparity.size(1) == 1 && image.dim() == 4 &&
          disparity.size(2) == image.size(2) && disparity.size(3) == image.size(3),
      "EdgeAwareSmoothness: disparity " << disparity.sizes() << ", image " << image.sizes());
  const at::Tensor mean = disparity.mean({2, 3}, true);
  const at::Tensor disp = disparity / (mean + 1e-7);
  using at::indexing::Slice;
  auto dx = [](const at::Tensor& t) {
    return (t.index({Slice(), Slice(), Slice(), Slice(0, -1)}) -
            t.index({Slice(), Slice(), Slice(), Slice(1)}))
        .abs();
  };
  auto dy = [](const at::Tensor& t) {
    return (t.index({Slice(), Slice(), Slice(0, -1), Slice()}) -
            t.index({Slice(), Slice(), Slice(1), Slice()}))
        .abs();
  };
  const at::Tensor weight_x = at::exp(-dx(image).mean(1, true));
  const at::Tensor weight_y = at::exp(-dy(image).mean(1, true));
  return (dx(disp) * weight_x).mean() + (dy(disp) * weight_y).mean();
}

at::Tensor RotationFromAxisAngle(const at::Tensor& axis_angle) {
  ENDOSCALE_CHECK(axis_angle.dim() == 3 && axis_angle.size(1) == 1 && axis_angle.size(2) == 3,
                  "RotationFromAxisAngle: expected (B, 1, 3), got " << axis_angle.sizes());
  const at::Tensor angle = axis_angle.norm(2, {2}, true);  // (B, 1, 1)
  const at::Tensor axis = axis_angle / (angle + 1e-7);
  const at::Tensor c = at::cos(angle), s = at::sin(angle), C = 1 - c;
  using at::indexing::Slice;
  const at::Tensor x = axis.index({Slice(), Slice(), 0}).unsqueeze(2);
  const at::Tensor y = axis.index({Slice(), Slice(), 1}).unsqueeze(2);
  const at::Tensor z = axis.index({Slice(), Slice(), 2}).unsqueeze(2);
  const int64_t B = axis_angle.size(0);
  at::Tensor R = at::zeros({B, 4, 4}, axis_angle.options());
  const at::Tensor rows[3][3] = {{x * x * C + c, x * y * C - z * s, z * x * C + y * s},
                                 {x * y * C + z * s, y * y * C + c, y * z * C - x * s},
                                 {z * x * C - y * s, y * z * C + x * s, z * z * C + c}};
  std::vector<at::Tensor> entries;
  for (int i = 0; i < 3; ++i) {
    std::vector<at::Tensor> row;
    for (int j = 0; j < 3; ++j) row.push_back(rows[i][j].reshape({B}));
    row.push_back(at::zeros({B}, axis_angle.options()));
    entries.push_back(at::stack(row, 1));
  }
  std::vector<at::Tensor> last(4, at::zeros({B}, axis_angle.options()));
  last[3] = at::ones({B}, axis_angle.options());
  entries.push_back(at::stack(last, 1));
  return at::stack(entries, 1);  // (B, 4, 4), built without in-place writes: autograd-safe
}

at::Tensor TransformFromParameters(const at::Tensor& axis_angle, const at::Tensor& translation,
                                   bool invert) {
  ENDOSCALE_CHECK(
      translation.dim() == 3 && translation.size(1) == 1 && translation.size(2) == 3,
      "TransformFromParameters: translation must be (B, 1, 3), got " << translation.sizes());
  at::Tensor R = RotationFromAxisAngle(axis_angle);
  at::Tensor t = translation.reshape({-1, 3, 1});
  if (invert) {
    R = R.transpose(1, 2);
    t = -t;
  }
  const int64_t B = t.size(0);
  const at::Tensor eye = at::eye(4, t.options()).unsqueeze(0).expand({B, 4, 4});
  using at::indexing::Slice;
  const at::Tensor T = at::cat({at::cat({eye.index({Slice(), Slice(0, 3), Slice(0, 3)}), t}, 2),
                                eye.index({Slice(), Slice(3, 4), Slice()})},
                               1);
  return invert ? at::matmul(R, T) : at::matmul(T, R);
}

MotionParameters MirroredHorizontally(const MotionParameters& motion) {
  const at::Tensor rotation_sign = at::tensor({1.f, -1.f, -1.f}, motion.axis_angle.options());
  const at::Tensor translation_sign = at::tensor({-1.f, 1.f, 1.f}, motion.translation.options());
  return {motion.axis_angle * rotation_sign, motion.translation * translation_sign};
}

at::Tensor WarpToTarget(const at::Tensor& source, const at::Tensor& target_depth,
                        const at::Tensor& K, const at::Tensor& cam_source_from_cam_target) {
  ENDOSCALE_CHECK(source.dim() == 4 && target_depth.dim() == 4 && target_depth.size(1) == 1 &&
                      source.size(2) == target_depth.size(2) &&
                      source.size(3) == target_depth.size(3),
                  "WarpToTarget: source " << source.sizes() << ", depth " << target_depth.sizes());
  const int64_t B = source.size(0), H = source.size(2), W = source.size(3);
  const auto options = target_depth.options();
  // Pixel grid (u, v, 1), u to the right: (3, H W).
  const at::Tensor v = at::arange(H, options).view({H, 1}).expand({H, W});
  const at::Tensor u = at::arange(W, options).view({1, W}).expand({H, W});
  const at::Tensor pixels =
      at::stack({u.reshape(-1), v.reshape(-1), at::ones({H * W}, options)}, 0);
  using at::indexing::Slice;
  const at::Tensor K3 = K.index({Slice(), Slice(0, 3), Slice(0, 3)});
  const at::Tensor rays = at::matmul(at::inverse(K3), pixels.unsqueeze(0).expand({B, 3, H * W}));
  const at::Tensor p_target = rays * target_depth.reshape({B, 1, H * W});
  const at::Tensor p_target_h = at::cat({p_target, at::ones({B, 1, H * W}, options)}, 1);
  const at::Tensor P =
      at::matmul(K, cam_source_from_cam_target).index({Slice(), Slice(0, 3), Slice()});
  const at::Tensor projected = at::matmul(P, p_target_h);  // (B, 3, H W)
  const at::Tensor uv = projected.index({Slice(), Slice(0, 2), Slice()}) /
                        (projected.index({Slice(), Slice(2, 3), Slice()}) + 1e-7);
  const at::Tensor scale = at::tensor({2.0 / (W - 1), 2.0 / (H - 1)}, options).view({1, 2, 1});
  const at::Tensor grid = (uv * scale - 1).view({B, 2, H, W}).permute({0, 2, 3, 1});
  return at::grid_sampler(source, grid, /*bilinear*/ 0, /*border*/ 1, /*align_corners*/ true);
}

MinReprojection MinimumReprojection(const at::Tensor& target,
                                    const std::vector<at::Tensor>& sources,
                                    const std::vector<at::Tensor>& warped, double identity_noise) {
  ENDOSCALE_CHECK(
      !sources.empty() && sources.size() == warped.size(),
      "MinimumReprojection: " << sources.size() << " sources, " << warped.size() << " warped");
  std::vector<at::Tensor> errors;
  for (const at::Tensor& s : sources) {
    at::Tensor e = PhotometricError(s, target);
    if (identity_noise > 0) e = e + at::randn_like(e) * identity_noise;
    errors.push_back(e);
  }
  for (const at::Tensor& w : warped) errors.push_back(PhotometricError(w, target));
  const at::Tensor all = at::cat(errors, 1);
  const auto [loss, index] = at::min(all, 1, true);
  MinReprojection out;
  out.loss = loss;
  out.warped_wins = index >= static_cast<int64_t>(sources.size());
  return out;
}

at::Tensor PhotometricTerm(const at::Tensor& per_pixel_loss, const at::Tensor& labels) {
  if (!labels.defined()) return per_pixel_loss.mean();
  ENDOSCALE_CHECK(labels.sizes() == per_pixel_loss.sizes(), "labels and loss differ in shape");
  const at::Tensor tissue = (labels == 0).to(per_pixel_loss.scalar_type());
  return (per_pixel_loss * tissue).sum() / tissue.sum().clamp_min(1);
}

at::Tensor ErodedMask(const at::Tensor& mask, int pixels) {
  ENDOSCALE_CHECK(pixels >= 0 && mask.dim() >= 2, "bad erosion of a mask");
  if (pixels == 0) return mask;
  const auto sizes = mask.sizes();
  const at::Tensor outside =
      (~mask).to(at::kFloat).reshape({-1, 1, sizes[sizes.size() - 2], sizes[sizes.size() - 1]});
  // OpenCV's elliptical element, the one the pipeline's samples and the validation's shaft
  // bias are eroded with (metrics/depth_metrics.cc): a pixel goes when the element, centred on
  // it, reaches the outside. Zero padding: outside the image counts as inside, as cv::erode's
  // default border does.
  const int window = 2 * pixels + 1;
  cv::Mat element;
  cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(window, window)).convertTo(element, CV_32F);
  const at::Tensor kernel = at::from_blob(element.ptr<float>(), {1, 1, window, window}, at::kFloat)
                                .clone()
                                .to(mask.device());
  const at::Tensor near_outside = at::conv2d(outside, kernel, {}, 1, pixels) > 0.5;
  return (~near_outside).reshape(sizes);
}

namespace {

// The mean of the middle half of `values` (1-D): the interquartile mean, robust as a median is
// and with a gradient to half the values.
at::Tensor InterquartileMean(const at::Tensor& values) {
  const int64_t n = values.size(0);
  const at::Tensor sorted = std::get<0>(values.sort());
  const int64_t begin = n / 4, end = std::max(begin + 1, n - n / 4);
  return sorted.slice(0, begin, end).mean();
}

}  // namespace

at::Tensor ShaftToTissueLoss(const at::Tensor& depth, const at::Tensor& gt,
                             const at::Tensor& labels, double max_gt, int min_pixels) {
  std::vector<at::Tensor> per_image;
  for (int64_t i = 0; i < depth.size(0); ++i) {
    const at::Tensor valid = (gt[i] > 0) & (gt[i] <= max_gt);
    const at::Tensor shaft = valid & ErodedMask(labels[i] == 1, 2);
    const at::Tensor tissue = valid & ErodedMask(labels[i] == 0, 2);
    if (shaft.sum().item<int64_t>() < min_pixels || tissue.sum().item<int64_t>() < min_pixels)
      continue;
    const at::Tensor d = at::log(depth[i]) - at::log(gt[i].clamp_min(1e-6));
    per_image.push_back(
        (InterquartileMean(d.masked_select(shaft)) - InterquartileMean(d.masked_select(tissue)))
            .abs());
  }
  if (per_image.empty()) return {};
  return at::stack(per_image).mean();
}

}  // namespace endoscale::train
