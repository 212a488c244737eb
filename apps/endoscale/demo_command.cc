#include <CLI/CLI.hpp>
#include <chrono>
#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "commands.h"
#include "endoscale/core/calibration_io.h"
#include "endoscale/core/errors.h"
#include "endoscale/eval/pose_protocol.h"
#include "endoscale/io/files.h"
#include "endoscale/pipeline/pose_record.h"
#include "endoscale/synth/analytic_scene.h"

namespace endoscale::app {

namespace {

struct DemoArgs {
  std::string output = "endoscale-demo";
  int scenes = 40;
  uint64_t seed = 1;
};

// Draws each solved instrument: its two edges (ideal lines mapped back through the
// distortion), the projected axis and the tip.
cv::Mat DrawOverlay(const cv::Mat& image, const Camera& camera, const PoseEstimate& estimate) {
  cv::Mat out = image.clone();
  for (const auto& p : estimate.instruments) {
    if (!p.axis_solved) continue;
    for (const auto& l : p.edges_ideal_px) {
      std::vector<cv::Point> pts;
      const Eigen::Vector2d dir(-l.y(), l.x());
      const Eigen::Vector2d foot = -l.z() * l.head<2>();
      const double span = camera.width() + camera.height();
      for (double t = -span; t <= span; t += 2) {
        const Eigen::Vector2d q = foot + t * dir;
        if (q.x() < -50 || q.y() < -50 || q.x() > camera.width() + 50 ||
            q.y() > camera.height() + 50)
          continue;
        const Eigen::Vector2d px = camera.NormalizedToPixel(camera.IdealToNormalized(q));
        pts.emplace_back(static_cast<int>(std::lround(px.x())),
                         static_cast<int>(std::lround(px.y())));
      }
      if (pts.size() > 1) cv::polylines(out, pts, false, cv::Scalar(0, 255, 255), 1, cv::LINE_AA);
    }
    if (p.tip_px) {
      cv::circle(out, cv::Point2d(p.tip_px->x(), p.tip_px->y()), 5, cv::Scalar(0, 255, 0), 2,
                 cv::LINE_AA);
    }
  }
  return out;
}

void WriteExampleFrames(const DemoArgs& args, const std::filesystem::path& dir, int count) {
  std::filesystem::create_directories(dir);
  RandomSceneOptions scene_options;
  for (int i = 0; i < count; ++i) {
    scene_options.distortion = (i % 2) == 1;
    const AnalyticScene scene = RandomAnalyticScene(scene_options, args.seed * 7919 + i);
    const RenderedFrame frame = RenderAnalyticScene(scene);
    char stem[32];
    std::snprintf(stem, sizeof(stem), "%06d", i);
    const std::string base = (dir / stem).string();
    SaveCamera(scene.camera, base + ".camera.yaml");
    WriteImageAtomic(base + ".png", frame.image);
    WriteImageAtomic(base + ".mask.png", frame.labels);
    WriteImageAtomic(base + ".depth.tiff", frame.depth_mm);
    const PoseEstimate estimate = EstimateInstrumentPoses(frame.labels, scene.camera, frame.image);
    nlohmann::json record = PoseRecordJson(std::string(stem) + ".png", estimate, {});
    nlohmann::json truth = nlohmann::json::array();
    for (const auto& m : scene.instruments) {
      truth.push_back(
          {{"tip_mm", {m.tip_cam.x(), m.tip_cam.y(), m.tip_cam.z()}},
           {"axis_direction",
            {m.axis_direction_cam.x(), m.axis_direction_cam.y(), m.axis_direction_cam.z()}},
           {"radius_mm", m.shaft_radius_mm}});
    }
    record["ground_truth"] = truth;
    WriteFileAtomic(base + ".pose.json", record.dump(2) + "\n");
    WriteImageAtomic(base + ".overlay.png", DrawOverlay(frame.image, scene.camera, estimate));
  }
}

int RunDemo(const DemoArgs& args) {
  if (args.scenes < 1) throw InputError("--scenes", "must be >= 1");
  const std::filesystem::path out(args.output);
  std::cout << "endoscale demo: instrument pose from synthetic endoscope frames with known truth\n"
            << "Depth (Monodepth2 + fusion + metric scale) is not in this build yet: this demo\n"
            << "measures the closed-form shaft geometry only, on the analytic scene generator.\n\n";
  const auto start = std::chrono::steady_clock::now();
  WriteExampleFrames(args, out / "frames", 6);

  std::vector<std::pair<std::string, PoseProtocolResult>> rows;
  auto run = [&](const std::string& label, bool distortion, bool binary, bool image) {
    PoseProtocolOptions o;
    o.num_scenes = args.scenes;
    o.seed = args.seed;
    o.scene.distortion = distortion;
    o.binary_mask = binary;
    o.use_image = image;
    rows.emplace_back(label, RunPoseProtocol(o));
  };
  run("label mask", false, false, false);
  run("label mask, distortion", true, false, false);
  run("binary mask", false, true, false);
  run("label mask + image", false, false, true);
  run("label mask + image, distortion", true, false, true);
  const std::string table = FormatPoseProtocolTable(rows);
  std::cout
      << args.scenes << " random scenes per row (640x512, focal 450-750 px, tip 45-110 mm, "
      << "R = 4.5 mm, shaft at 10-60 deg to the image plane; distortion k1 in [-0.35, -0.15]):\n\n"
      << table << "\n"
      << "Paper (SurRoL simulator): Ori X 1.46, Ori Y 3.22 deg, tip 1.22 / 1.15 / 2.36 mm.\n";
  WriteFileAtomic((out / "pose_accuracy.md").string(), table);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::cout << "\nwrote " << (out / "frames").string()
            << "/ (image, label mask, depth, camera, pose JSON with ground truth, overlay)\n"
            << "wrote " << (out / "pose_accuracy.md").string() << "\n"
            << "total " << seconds << " s (mostly rendering)\n";
  return 0;
}

}  // namespace

Command DemoCommand() {
  return {"demo", "render synthetic frames with known truth, solve them, print the accuracy",
          [](CLI::App& sub) {
            auto args = std::make_shared<DemoArgs>();
            sub.add_option("--output", args->output, "output folder")->capture_default_str();
            sub.add_option("--scenes", args->scenes, "random scenes per table row")
                ->capture_default_str();
            sub.add_option("--seed", args->seed, "seed of the scenes")->capture_default_str();
            return [args]() { return RunDemo(*args); };
          }};
}

}  // namespace endoscale::app
