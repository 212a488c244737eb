#include "endoscale/pose/silhouette_check.h"

#include "endoscale/core/errors.h"

namespace endoscale {

std::optional<double> SilhouetteFill(const InstrumentPose& pose, const Camera& camera,
                                     const cv::Mat& tool_mask, int stride_px, const cv::Mat& seen) {
  ENDOSCALE_CHECK(tool_mask.type() == CV_8U && tool_mask.cols == camera.width() &&
                      tool_mask.rows == camera.height(),
                  "SilhouetteFill: a CV_8U mask of the camera's size");
  ENDOSCALE_CHECK(seen.empty() || (seen.type() == CV_8U && seen.size() == tool_mask.size()),
                  "SilhouetteFill: a CV_8U seen mask of the camera's size");
  const bool has_tip = pose.tip_cam.has_value();
  const double s_tip = has_tip ? pose.axis.AxialCoordinate(*pose.tip_cam) : 0.0;
  // The grid's rays are the camera's, undistorted once for every frame and instrument.
  const std::vector<Eigen::Vector2d>& rays = camera.NormalizedGrid(stride_px);
  const int columns = (tool_mask.cols - stride_px / 2 + stride_px - 1) / stride_px;
  const int rows = (tool_mask.rows - stride_px / 2 + stride_px - 1) / stride_px;
  ENDOSCALE_CHECK(rays.size() == static_cast<size_t>(columns) * rows, "the camera's grid layout");
  int inside = 0, on_tool = 0;
  for (size_t k = 0; k < rays.size(); ++k) {
    const auto depth = CylinderSurfaceDepth(pose.axis, rays[k]);
    if (!depth || !(*depth > 0)) continue;
    const Eigen::Vector3d p = *depth * Eigen::Vector3d(rays[k].x(), rays[k].y(), 1);
    if (has_tip && pose.axis.AxialCoordinate(p) < s_tip) continue;
    const int u = stride_px / 2 + static_cast<int>(k % columns) * stride_px;
    const int v = stride_px / 2 + static_cast<int>(k / columns) * stride_px;
    if (!seen.empty() && !seen.at<uint8_t>(v, u)) continue;
    ++inside;
    if (tool_mask.at<uint8_t>(v, u)) ++on_tool;
  }
  if (inside == 0) return std::nullopt;
  return static_cast<double>(on_tool) / inside;
}

}  // namespace endoscale
