#include "endoscale/io/ply.h"

#include <cstring>

#include "endoscale/core/errors.h"
#include "endoscale/io/files.h"

namespace endoscale {

size_t WritePointCloudPly(const std::string& path, const cv::Mat& depth_mm, const cv::Mat& bgr,
                          const Camera& camera, int stride) {
  if (depth_mm.type() != CV_32F || depth_mm.cols != camera.width() ||
      depth_mm.rows != camera.height()) {
    throw InputError(path, "point cloud needs a CV_32F depth map of the calibration's size");
  }
  if (!bgr.empty() && (bgr.size() != depth_mm.size() || bgr.type() != CV_8UC3)) {
    throw InputError(path, "point cloud colours need an 8-bit BGR image of the depth's size");
  }
  if (stride < 1) throw InputError("--ply-stride", "must be >= 1");
  std::vector<Eigen::Vector2d> px;
  for (int v = 0; v < depth_mm.rows; v += stride) {
    for (int u = 0; u < depth_mm.cols; u += stride) {
      if (depth_mm.at<float>(v, u) > 0) px.emplace_back(u, v);
    }
  }
  const std::vector<Eigen::Vector2d> rays = camera.PixelsToNormalized(px);
  std::string body;
  body.reserve(px.size() * 15);
  for (size_t i = 0; i < px.size(); ++i) {
    const int u = static_cast<int>(px[i].x()), v = static_cast<int>(px[i].y());
    const float z = depth_mm.at<float>(v, u);
    const float xyz[3] = {static_cast<float>(rays[i].x() * z), static_cast<float>(rays[i].y() * z),
                          z};
    body.append(reinterpret_cast<const char*>(xyz), sizeof(xyz));
    const cv::Vec3b c = bgr.empty() ? cv::Vec3b(160, 160, 160) : bgr.at<cv::Vec3b>(v, u);
    const char rgb[3] = {static_cast<char>(c[2]), static_cast<char>(c[1]), static_cast<char>(c[0])};
    body.append(rgb, 3);
  }
  const std::string header =
      "ply\nformat binary_little_endian 1.0\ncomment endoscale, mm, camera frame\n"
      "element vertex " +
      std::to_string(px.size()) +
      "\nproperty float x\nproperty float y\nproperty float z\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\n"
      "end_header\n";
  WriteFileAtomic(path, header + body);
  return px.size();
}

}  // namespace endoscale
