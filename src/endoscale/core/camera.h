#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

namespace endoscale {

// Lens distortion models, with OpenCV's coefficient orders.
enum class DistortionModel {
  kNone,      // pinhole
  kPlumbBob,  // radial-tangential: k1 k2 p1 p2 [k3 [k4 k5 k6]] (4, 5 or 8 coefficients)
  kFisheye,   // OpenCV fisheye (Kannala-Brandt): k1 k2 k3 k4
};

// "none", "plumb_bob", "fisheye".
std::string ToString(DistortionModel model);

// The raw numbers of a calibration, as read from a file or written by hand.
struct CameraParams {
  int width = 0;  // image size at which K was calibrated, pixels
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;  // pixels; (0, 0) is the centre of the top-left pixel
  DistortionModel model = DistortionModel::kNone;
  std::vector<double> coeffs;  // as OpenCV orders them; empty for kNone

  // Throws InputError "<source>: <field>: <what is wrong>" for a non-positive size or focal
  // length, a principal point outside the image, a NaN, or a coefficient count the model
  // does not have.
  void Check(const std::string& source = "camera") const;
};

// A calibrated monocular camera. Frame: x right, y down, z forward (OpenCV); pixels (u, v)
// with (0, 0) at the centre of the top-left pixel. Three kinds of 2D coordinates appear:
//   distorted pixels   - what the sensor records;
//   normalised coords  - x = (X/Z, Y/Z), undistorted, what all line geometry uses;
//   ideal pixels       - K [x y 1]: undistorted but in pixel units, where pixel-sized
//                        thresholds (line-fit residuals) still mean what they say.
// Distortion and undistortion use OpenCV's functions (undistortion iterated to convergence).
class Camera {
 public:
  // Validates `params` (see CameraParams::Check) with `source` naming them in messages.
  explicit Camera(CameraParams params, const std::string& source = "camera");

  const CameraParams& params() const { return params_; }
  int width() const { return params_.width; }
  int height() const { return params_.height; }
  Eigen::Matrix3d K() const;
  bool HasDistortion() const;

  // Distorted pixels -> normalised undistorted coordinates.
  std::vector<Eigen::Vector2d> PixelsToNormalized(const std::vector<Eigen::Vector2d>& px) const;
  Eigen::Vector2d PixelToNormalized(const Eigen::Vector2d& px) const;

  // Normalised undistorted coordinates -> distorted pixels.
  std::vector<Eigen::Vector2d> NormalizedToPixels(const std::vector<Eigen::Vector2d>& xy) const;
  Eigen::Vector2d NormalizedToPixel(const Eigen::Vector2d& xy) const;

  // Distorted pixels -> ideal (undistorted) pixels, K * undistort(px).
  std::vector<Eigen::Vector2d> PixelsToIdeal(const std::vector<Eigen::Vector2d>& px) const;

  // Ideal pixels <-> normalised coordinates (K only, no distortion).
  Eigen::Vector2d IdealToNormalized(const Eigen::Vector2d& ideal_px) const;
  Eigen::Vector2d NormalizedToIdeal(const Eigen::Vector2d& xy) const;

  // The normalised coordinates of the pixels (stride/2 + i stride, stride/2 + j stride) of a
  // grid over the image, row by row: the same as PixelsToNormalized on those pixels, computed
  // once per camera and stride and shared by its copies, for per-frame tests that sample the
  // whole image (undistorting 36k points costs about 18 ms). Thread-safe; stride_px >= 1.
  const std::vector<Eigen::Vector2d>& NormalizedGrid(int stride_px) const;

  // Projects a camera-frame point (mm) to a distorted pixel. Requires p_cam.z() > 0.
  Eigen::Vector2d ProjectToPixel(const Eigen::Vector3d& p_cam) const;

  // The same camera for an image resized to new_width x new_height: fx and cx scale with
  // the width ratio s, fy and cy with the height ratio, and because pixel (0, 0) is a pixel
  // centre, c' = s (c + 1/2) - 1/2. Distortion coefficients act on normalised coordinates
  // and are unchanged. Throws InputError for a non-positive size.
  Camera Resized(int new_width, int new_height) const;

 private:
  struct GridCache;
  CameraParams params_;
  std::shared_ptr<GridCache> grids_;  // NormalizedGrid's, shared by copies
};

}  // namespace endoscale
