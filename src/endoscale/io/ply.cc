#include "endoscale/io/ply.h"

#include <cstring>

#include "endoscale/core/errors.h"
#include "endoscale/io/files.h"

namespace endoscale {

cv::Mat RayGrid(const Camera& camera, int stride) {
  if (stride < 1) throw OptionError("ply stride", "must be >= 1");
  const int rows = (camera.height() + stride - 1) / stride;
  const int cols = (camera.width() + stride - 1) / stride;
  std::vector<Eigen::Vector2d> px;
  px.reserve(static_cast<size_t>(rows) * cols);
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) px.emplace_back(c * stride, r * stride);
  }
  const std::vector<Eigen::Vector2d> rays = camera.PixelsToNormalized(px);
  cv::Mat grid(rows, cols, CV_32FC2);
  for (int i = 0; i < rows * cols; ++i) {
    grid.at<cv::Vec2f>(i / cols, i % cols) =
        cv::Vec2f(static_cast<float>(rays[i].x()), static_cast<float>(rays[i].y()));
  }
  return grid;
}

size_t WritePointCloudPly(const std::string& path, const cv::Mat& depth_mm, const cv::Mat& bgr,
                          const Camera& camera, int stride) {
  if (depth_mm.cols != camera.width() || depth_mm.rows != camera.height()) {
    throw InputError(path, "point cloud needs a depth map of the calibration's size");
  }
  return WritePointCloudPly(path, depth_mm, bgr, RayGrid(camera, stride), stride);
}

size_t WritePointCloudPly(const std::string& path, const cv::Mat& depth_mm, const cv::Mat& bgr,
                          const cv::Mat& ray_grid, int stride) {
  if (depth_mm.type() != CV_32F) throw InputError(path, "point cloud needs a CV_32F depth map");
  if (!bgr.empty() && (bgr.size() != depth_mm.size() || bgr.type() != CV_8UC3)) {
    throw InputError(path, "point cloud colours need an 8-bit BGR image of the depth's size");
  }
  if (stride < 1) throw OptionError("ply stride", "must be >= 1");
  if (ray_grid.type() != CV_32FC2 || ray_grid.rows != (depth_mm.rows + stride - 1) / stride ||
      ray_grid.cols != (depth_mm.cols + stride - 1) / stride) {
    throw InputError(path, "ray grid does not match the depth map and stride");
  }
  std::string body;
  size_t count = 0;
  for (int r = 0; r < ray_grid.rows; ++r) {
    for (int c = 0; c < ray_grid.cols; ++c) {
      const int u = c * stride, v = r * stride;
      const float z = depth_mm.at<float>(v, u);
      if (!(z > 0)) continue;
      const cv::Vec2f ray = ray_grid.at<cv::Vec2f>(r, c);
      const float xyz[3] = {ray[0] * z, ray[1] * z, z};
      body.append(reinterpret_cast<const char*>(xyz), sizeof(xyz));
      const cv::Vec3b col = bgr.empty() ? cv::Vec3b(160, 160, 160) : bgr.at<cv::Vec3b>(v, u);
      const char rgb[3] = {static_cast<char>(col[2]), static_cast<char>(col[1]),
                           static_cast<char>(col[0])};
      body.append(rgb, 3);
      ++count;
    }
  }
  const std::string header =
      "ply\nformat binary_little_endian 1.0\ncomment endoscale: mm, camera frame\n"
      "element vertex " +
      std::to_string(count) +
      "\nproperty float x\nproperty float y\nproperty float z\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n";
  WriteFileAtomic(path, header + body);
  return count;
}

}  // namespace endoscale
