#include "endoscale/core/camera.h"

#include <cmath>
#include <map>
#include <mutex>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <sstream>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

std::string Str(double v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

cv::Matx33d CvK(const CameraParams& p) {
  return cv::Matx33d(p.fx, 0, p.cx, 0, p.fy, p.cy, 0, 0, 1);
}

std::vector<cv::Point2d> ToCv(const std::vector<Eigen::Vector2d>& pts) {
  std::vector<cv::Point2d> out;
  out.reserve(pts.size());
  for (const auto& p : pts) out.emplace_back(p.x(), p.y());
  return out;
}

std::vector<Eigen::Vector2d> FromCv(const std::vector<cv::Point2d>& pts) {
  std::vector<Eigen::Vector2d> out;
  out.reserve(pts.size());
  for (const auto& p : pts) out.emplace_back(p.x, p.y);
  return out;
}

// OpenCV's default of 5 fixed-point iterations leaves errors of pixels near the corners of a
// strongly distorted (k1 ~ -0.35) image; iterate until the reprojection error, in normalised
// coordinates, is below 1e-10 (about 1e-7 px): 1e-14 cost a fifth of the pose solve for nothing
// (the round trip stays below 1e-6 px, tested).
const cv::TermCriteria kUndistortCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 200,
                                          1e-10);

}  // namespace

std::string ToString(DistortionModel model) {
  switch (model) {
    case DistortionModel::kNone:
      return "none";
    case DistortionModel::kPlumbBob:
      return "plumb_bob";
    case DistortionModel::kFisheye:
      return "fisheye";
  }
  return "unknown";
}

void CameraParams::Check(const std::string& source) const {
  auto fail = [&](const std::string& field, const std::string& what) {
    throw InputError(source + ": " + field + ": " + what);
  };
  if (width <= 0) fail("image_width", "must be positive, got " + std::to_string(width));
  if (height <= 0) fail("image_height", "must be positive, got " + std::to_string(height));
  const std::pair<const char*, double> entries[] = {{"fx", fx}, {"fy", fy}, {"cx", cx}, {"cy", cy}};
  for (const auto& [name, value] : entries) {
    if (!std::isfinite(value)) fail("camera_matrix", std::string(name) + " is not finite");
  }
  if (fx <= 0) fail("camera_matrix", "fx must be positive, got " + Str(fx));
  if (fy <= 0) fail("camera_matrix", "fy must be positive, got " + Str(fy));
  if (cx < -0.5 || cx > width - 0.5) {
    fail("camera_matrix",
         "cx = " + Str(cx) + " lies outside the image width " + std::to_string(width));
  }
  if (cy < -0.5 || cy > height - 0.5) {
    fail("camera_matrix",
         "cy = " + Str(cy) + " lies outside the image height " + std::to_string(height));
  }
  for (size_t i = 0; i < coeffs.size(); ++i) {
    if (!std::isfinite(coeffs[i])) {
      fail("distortion_coefficients", "coefficient " + std::to_string(i) + " is not finite");
    }
  }
  const size_t n = coeffs.size();
  switch (model) {
    case DistortionModel::kNone:
      if (n != 0) fail("distortion_coefficients", "model 'none' takes no coefficients");
      break;
    case DistortionModel::kPlumbBob:
      if (n != 4 && n != 5 && n != 8) {
        fail("distortion_coefficients",
             "plumb_bob takes 4, 5 or 8 coefficients (k1 k2 p1 p2 [k3 [k4 k5 k6]]), got " +
                 std::to_string(n));
      }
      break;
    case DistortionModel::kFisheye:
      if (n != 4) {
        fail("distortion_coefficients",
             "fisheye takes 4 coefficients (k1 k2 k3 k4), got " + std::to_string(n));
      }
      break;
  }
}

struct Camera::GridCache {
  std::mutex mutex;
  std::map<int, std::vector<Eigen::Vector2d>> by_stride;  // references stay valid on insert
};

Camera::Camera(CameraParams params, const std::string& source)
    : params_(std::move(params)), grids_(std::make_shared<GridCache>()) {
  params_.Check(source);
}

const std::vector<Eigen::Vector2d>& Camera::NormalizedGrid(int stride_px) const {
  ENDOSCALE_CHECK(stride_px >= 1, "NormalizedGrid: stride_px >= 1");
  std::lock_guard<std::mutex> lock(grids_->mutex);
  auto it = grids_->by_stride.find(stride_px);
  if (it == grids_->by_stride.end()) {
    std::vector<Eigen::Vector2d> px;
    for (int v = stride_px / 2; v < height(); v += stride_px) {
      for (int u = stride_px / 2; u < width(); u += stride_px) px.emplace_back(u, v);
    }
    it = grids_->by_stride.emplace(stride_px, PixelsToNormalized(px)).first;
  }
  return it->second;
}

Eigen::Matrix3d Camera::K() const {
  Eigen::Matrix3d K;
  K << params_.fx, 0, params_.cx, 0, params_.fy, params_.cy, 0, 0, 1;
  return K;
}

bool Camera::HasDistortion() const {
  if (params_.model == DistortionModel::kNone) return false;
  for (double c : params_.coeffs) {
    if (c != 0.0) return true;
  }
  return false;
}

std::vector<Eigen::Vector2d> Camera::PixelsToNormalized(
    const std::vector<Eigen::Vector2d>& px) const {
  if (px.empty()) return {};
  if (!HasDistortion()) {
    std::vector<Eigen::Vector2d> out;
    out.reserve(px.size());
    for (const auto& p : px) out.push_back(IdealToNormalized(p));
    return out;
  }
  std::vector<cv::Point2d> dst;
  if (params_.model == DistortionModel::kFisheye) {
    cv::fisheye::undistortPoints(ToCv(px), dst, CvK(params_), params_.coeffs, cv::noArray(),
                                 cv::noArray(), kUndistortCriteria);
  } else {
    cv::undistortPoints(ToCv(px), dst, CvK(params_), params_.coeffs, cv::noArray(), cv::noArray(),
                        kUndistortCriteria);
  }
  return FromCv(dst);
}

Eigen::Vector2d Camera::PixelToNormalized(const Eigen::Vector2d& px) const {
  return PixelsToNormalized({px}).front();
}

std::vector<Eigen::Vector2d> Camera::NormalizedToPixels(
    const std::vector<Eigen::Vector2d>& xy) const {
  if (xy.empty()) return {};
  if (!HasDistortion()) {
    std::vector<Eigen::Vector2d> out;
    out.reserve(xy.size());
    for (const auto& p : xy) out.push_back(NormalizedToIdeal(p));
    return out;
  }
  std::vector<cv::Point2d> dst;
  if (params_.model == DistortionModel::kFisheye) {
    cv::fisheye::distortPoints(ToCv(xy), dst, CvK(params_), params_.coeffs);
  } else {
    std::vector<cv::Point3d> rays;
    rays.reserve(xy.size());
    for (const auto& p : xy) rays.emplace_back(p.x(), p.y(), 1.0);
    cv::projectPoints(rays, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), CvK(params_), params_.coeffs,
                      dst);
  }
  return FromCv(dst);
}

Eigen::Vector2d Camera::NormalizedToPixel(const Eigen::Vector2d& xy) const {
  return NormalizedToPixels({xy}).front();
}

std::vector<Eigen::Vector2d> Camera::PixelsToIdeal(const std::vector<Eigen::Vector2d>& px) const {
  std::vector<Eigen::Vector2d> out = PixelsToNormalized(px);
  for (auto& p : out) p = NormalizedToIdeal(p);
  return out;
}

Eigen::Vector2d Camera::IdealToNormalized(const Eigen::Vector2d& ideal_px) const {
  return {(ideal_px.x() - params_.cx) / params_.fx, (ideal_px.y() - params_.cy) / params_.fy};
}

Eigen::Vector2d Camera::NormalizedToIdeal(const Eigen::Vector2d& xy) const {
  return {params_.fx * xy.x() + params_.cx, params_.fy * xy.y() + params_.cy};
}

Eigen::Vector2d Camera::ProjectToPixel(const Eigen::Vector3d& p_cam) const {
  ENDOSCALE_CHECK(p_cam.z() > 0, "point behind the camera: z = " << p_cam.z());
  return NormalizedToPixel(p_cam.head<2>() / p_cam.z());
}

Camera Camera::Resized(int new_width, int new_height) const {
  if (new_width <= 0 || new_height <= 0) {
    throw InputError("resize", "target size must be positive, got " + std::to_string(new_width) +
                                   "x" + std::to_string(new_height));
  }
  const double sx = static_cast<double>(new_width) / params_.width;
  const double sy = static_cast<double>(new_height) / params_.height;
  CameraParams p = params_;
  p.width = new_width;
  p.height = new_height;
  p.fx = sx * params_.fx;
  p.fy = sy * params_.fy;
  p.cx = sx * (params_.cx + 0.5) - 0.5;
  p.cy = sy * (params_.cy + 0.5) - 0.5;
  return Camera(p, "resized camera");
}

}  // namespace endoscale
