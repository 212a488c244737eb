#include "endoscale/eval/pose_protocol.h"

#include <algorithm>
#include <chrono>
#include <cstdio>

#include "endoscale/core/errors.h"
#include "endoscale/core/statistics.h"

namespace endoscale {
void PoseProtocolOptions::Check() const {
  if (num_scenes < 1) throw InputError("PoseProtocolOptions", "num_scenes must be >= 1");
  if (supersampling < 1) throw InputError("PoseProtocolOptions", "supersampling must be >= 1");
  scene.Check();
  pose.Check();
}

PoseProtocolResult RunPoseProtocol(const PoseProtocolOptions& options) {
  options.Check();
  PoseProtocolResult result;
  double total_ms = 0;
  std::vector<double> angles, tip_x, tip_y, tip_z;
  for (int i = 0; i < options.num_scenes; ++i) {
    const AnalyticScene scene = RandomAnalyticScene(options.scene, options.seed * 100003 + i);
    RenderOptions render;
    render.render_image = options.use_image;
    render.supersampling = options.supersampling;
    const RenderedFrame frame = RenderAnalyticScene(scene, render);
    const cv::Mat mask = options.binary_mask ? cv::Mat((frame.labels > 0) / 255) : frame.labels;

    const auto start = std::chrono::steady_clock::now();
    const PoseEstimate estimate =
        EstimateInstrumentPoses(mask, scene.camera, frame.image, options.pose);
    total_ms +=
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    ++result.scenes;
    // Match each true instrument with the estimate whose tip is nearest.
    for (const InstrumentModel& truth : scene.instruments) {
      const InstrumentPose* best = nullptr;
      double best_distance = 1e300;
      for (const auto& p : estimate.instruments) {
        if (p.status != Status::kOk || !p.tip_cam) continue;
        const double d = (*p.tip_cam - truth.tip_cam).norm();
        if (d < best_distance) {
          best_distance = d;
          best = &p;
        }
      }
      if (!best) continue;
      ++result.solved;
      const PoseErrors e = ComputePoseErrors(best->axis.direction, *best->tip_cam,
                                             truth.axis_direction_cam, truth.tip_cam);
      result.errors.push_back(e);
      angles.push_back(e.angle_deg);
      tip_x.push_back(e.tip_abs_mm.x());
      tip_y.push_back(e.tip_abs_mm.y());
      tip_z.push_back(e.tip_abs_mm.z());
      result.mean_angle_deg += e.angle_deg;
      result.mean_ori_x_deg += e.ori_x_deg;
      result.mean_ori_y_deg += e.ori_y_deg;
      result.mean_tip_abs_mm += e.tip_abs_mm;
    }
    result.scenes += static_cast<int>(scene.instruments.size()) - 1;
  }
  if (result.solved > 0) {
    result.mean_angle_deg /= result.solved;
    result.mean_ori_x_deg /= result.solved;
    result.mean_ori_y_deg /= result.solved;
    result.mean_tip_abs_mm /= result.solved;
    result.median_angle_deg = Median(angles);
    result.median_tip_abs_mm = Eigen::Vector3d(Median(tip_x), Median(tip_y), Median(tip_z));
  }
  result.mean_solve_ms = total_ms / options.num_scenes;
  return result;
}

std::string FormatPoseProtocolTable(
    const std::vector<std::pair<std::string, PoseProtocolResult>>& rows) {
  std::string out =
      "| input | solved | median angle (deg) | Ori X (deg) | Ori Y (deg) | tip |dx| | tip |dy| | "
      "tip |dz| (mm, mean) | ms/frame |\n"
      "|---|---|---|---|---|---|---|---|---|\n";
  char line[512];
  for (const auto& [label, r] : rows) {
    std::snprintf(
        line, sizeof(line), "| %s | %d/%d | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f |\n",
        label.c_str(), r.solved, r.scenes, r.median_angle_deg, r.mean_ori_x_deg, r.mean_ori_y_deg,
        r.mean_tip_abs_mm.x(), r.mean_tip_abs_mm.y(), r.mean_tip_abs_mm.z(), r.mean_solve_ms);
    out += line;
  }
  return out;
}

}  // namespace endoscale
