#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "commands.h"
#include "endoscale/core/calibration_io.h"
#include "endoscale/core/errors.h"
#include "endoscale/eval/depth_metrics.h"
#include "endoscale/eval/pose_errors.h"
#include "endoscale/eval/pose_protocol.h"
#include "endoscale/io/files.h"
#include "endoscale/pipeline/frame_outputs.h"
#include "endoscale/pipeline/pose_record.h"
#include "endoscale/pipeline/run_pipeline.h"
#include "endoscale/synth/analytic_scene.h"

namespace endoscale::app {

namespace {

struct DemoArgs {
  std::string output = "endoscale-demo";
  int scenes = 20;
  int frames = 12;
  uint64_t seed = 1;
};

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
    WriteImageAtomic(base + ".overlay.png",
                     DrawOverlay(frame.image, estimate, scene.camera, std::string(stem)));
  }
}

// A short sequence with known truth: an instrument moving across smooth tissue, withdrawn
// for two frames. The relative depth stands in for a network (none is trained yet): the true
// inverse depth through an affine map the pipeline does not know, with 2 % pixel noise and a
// 3 % smooth error across the image, so that the scale recovery is what is measured.
struct DemoSequence {
  std::vector<cv::Mat> depth_mm;
  std::vector<AnalyticScene> scenes;
};

DemoSequence WriteSequence(const DemoArgs& args, const std::filesystem::path& dir) {
  namespace fs = std::filesystem;
  for (const char* sub : {"frames", "masks", "relative"}) fs::create_directories(dir / sub);
  RandomSceneOptions scene_options;
  scene_options.distortion = true;
  const AnalyticScene base = RandomAnalyticScene(scene_options, 1000003 + args.seed);
  SaveCamera(base.camera, (dir / "camera.yaml").string());
  DemoSequence seq;
  RenderOptions render;
  render.supersampling = 2;
  render.noise_std = 2;
  for (int i = 0; i < args.frames; ++i) {
    AnalyticScene scene = base;
    for (auto& tool : scene.instruments) {
      tool.tip_cam += Eigen::Vector3d(0.6 * i, 0.3 * std::sin(0.5 * i), 0.8 * i);
    }
    if (i == args.frames / 2 || i == args.frames / 2 + 1) scene.instruments.clear();
    render.noise_seed = 17 + i;
    const RenderedFrame f = RenderAnalyticScene(scene, render);
    char stem[16];
    std::snprintf(stem, sizeof(stem), "%06d", i);
    WriteImageAtomic((dir / "frames" / (std::string(stem) + ".png")).string(), f.image);
    WriteImageAtomic((dir / "masks" / (std::string(stem) + ".png")).string(), f.labels);
    cv::Mat rel(f.depth_mm.size(), CV_32F);
    cv::RNG rng(args.seed * 31 + i);
    for (int v = 0; v < rel.rows; ++v) {
      for (int u = 0; u < rel.cols; ++u) {
        const double smooth = 1 + 0.03 * std::sin(u / 90.0 + 0.4 * i) * std::cos(v / 70.0);
        rel.at<float>(v, u) = static_cast<float>((40.0 / f.depth_mm.at<float>(v, u) + 0.02) *
                                                 smooth * (1 + rng.gaussian(0.02)));
      }
    }
    WriteImageAtomic((dir / "relative" / (std::string(stem) + ".tiff")).string(), rel);
    seq.depth_mm.push_back(f.depth_mm);
    seq.scenes.push_back(scene);
  }
  return seq;
}

void RunSequenceDemo(const DemoArgs& args, const std::filesystem::path& out) {
  namespace fs = std::filesystem;
  const fs::path dir = out / "sequence";
  const DemoSequence seq = WriteSequence(args, dir);
  RunOptions run;
  run.input = (dir / "frames").string();
  run.camera_path = (dir / "camera.yaml").string();
  run.output_dir = (dir / "output").string();
  run.mask.clear();  // segmented by the colour segmenter (the true masks are in masks/)
  run.relative_depth = (dir / "relative").string();
  run.relative_kind = RelativeDepthKind::kDisparity;
  run.ply = true;
  run.ply_stride = 4;
  run.verbosity = Verbosity::kQuiet;
  const RunSummary summary = RunPipeline(run, std::cerr);

  // Depth against the truth: metric (the recovered scale, no median scaling) and the usual
  // median-scaled protocol; the scale factor median(gt) / median(pred) per frame.
  std::vector<double> abs_rel, rmse, mae, delta1, abs_rel_median, ratio;
  std::vector<PoseErrors> pose_errors;
  for (size_t i = 0; i < summary.rows.size(); ++i) {
    const RunFrameRow& row = summary.rows[i];
    const fs::path depth_path = dir / "output" / (row.frame + ".depth.tiff");
    if (row.status == "error" || !fs::exists(depth_path)) continue;
    const cv::Mat depth = ReadImageFile(depth_path.string(), cv::IMREAD_UNCHANGED);
    const std::vector<float> pred(depth.begin<float>(), depth.end<float>());
    const std::vector<float> gt(seq.depth_mm[i].begin<float>(), seq.depth_mm[i].end<float>());
    DepthMetricsOptions metric;
    metric.max_depth_mm = 300;
    if (auto m = ComputeDepthMetrics(pred, gt, metric)) {
      abs_rel.push_back(m->abs_rel);
      rmse.push_back(m->rmse);
      mae.push_back(m->mae);
      delta1.push_back(m->a1);
    }
    metric.median_scaling = true;
    if (auto m = ComputeDepthMetrics(pred, gt, metric)) {
      abs_rel_median.push_back(m->abs_rel);
      ratio.push_back(m->ratio);
    }
    std::ifstream in((dir / "output" / (row.frame + ".json")).string());
    const nlohmann::json record = nlohmann::json::parse(in);
    for (const auto& inst : record["instruments"]) {
      if (inst.value("status", "") != "ok" || inst["tip_mm"].is_null()) continue;
      const auto& truth = seq.scenes[i].instruments.front();
      const auto v = [](const nlohmann::json& a) { return Eigen::Vector3d(a[0], a[1], a[2]); };
      pose_errors.push_back(ComputePoseErrors(v(inst["axis_direction"]), v(inst["tip_mm"]),
                                              truth.axis_direction_cam, truth.tip_cam));
    }
  }
  const auto mean = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return v.empty() ? 0.0 : s / v.size();
  };
  const auto stdev = [&](const std::vector<double>& v) {
    const double m = mean(v);
    double s = 0;
    for (double x : v) s += (x - m) * (x - m);
    return v.size() > 1 ? std::sqrt(s / (v.size() - 1)) : 0.0;
  };
  std::vector<double> ori_x, ori_y, tip_x, tip_y, tip_z;
  for (const auto& e : pose_errors) {
    ori_x.push_back(e.ori_x_deg);
    ori_y.push_back(e.ori_y_deg);
    tip_x.push_back(e.tip_abs_mm.x());
    tip_y.push_back(e.tip_abs_mm.y());
    tip_z.push_back(e.tip_abs_mm.z());
  }
  std::printf(
      "Metric depth on a %d-frame synthetic sequence (640x512, k1 distortion, the tool\n"
      "withdrawn in two frames), the colour segmenter, a stand-in relative depth:\n",
      args.frames);
  std::printf("  frames: %d with their own scale, %d carried, %d without, %d failed\n",
              summary.frames_with_scale, summary.frames_carried, summary.frames_without_scale,
              summary.frames_failed);
  std::printf(
      "  metric (no median scaling): Abs Rel %.4f  RMSE %.2f mm  MAE %.2f mm  d<1.25 %.3f\n",
      mean(abs_rel), mean(rmse), mean(mae), mean(delta1));
  std::printf("  scale factor median(gt)/median(pred): %.4f +- %.4f; median-scaled Abs Rel %.4f\n",
              mean(ratio), stdev(ratio), mean(abs_rel_median));
  std::printf(
      "  instrument pose (%zu solved): Ori X %.3f  Ori Y %.3f deg; tip %.2f / %.2f / %.2f mm\n",
      pose_errors.size(), mean(ori_x), mean(ori_y), mean(tip_x), mean(tip_y), mean(tip_z));
  std::printf("  time per frame (ms):");
  for (const auto& [stage, ms] : summary.mean_stage_ms) std::printf(" %s %.1f", stage.c_str(), ms);
  std::printf("\n  Paper (real data, its recovered scale): scale 0.959 +- 0.043, Abs Rel 0.110.\n");
  std::printf(
      "  The relative depth is not a network's: no depth model is trained yet, so it is the\n"
      "  true inverse depth through an unknown affine map with 2 %% noise and a 3 %% smooth\n"
      "  error; this measures segmentation (the colour segmenter, no weights), geometry and\n"
      "  scale recovery, not a depth network.\n\n");
  std::printf(
      "wrote %s/ (frames, masks, relative maps, camera.yaml; output/ with depth TIFF/PNG,\n"
      "overlays, JSON records, PLY point clouds, summary.json / summary.csv)\n",
      dir.string().c_str());
}

int RunDemo(const DemoArgs& args) {
  if (args.scenes < 1) throw InputError("--scenes", "must be >= 1");
  if (args.frames < 4) throw InputError("--frames", "must be >= 4");
  const std::filesystem::path out(args.output);
  std::cout << "endoscale demo: metric depth and instrument pose on synthetic endoscope frames\n"
            << "with known truth (the analytic scene generator)\n\n";
  const auto start = std::chrono::steady_clock::now();
  RunSequenceDemo(args, out);
  std::cout << "\nInstrument pose alone, from masks (and images), on random scenes:\n";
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
            sub.add_option("--frames", args->frames, "frames of the metric-depth sequence")
                ->capture_default_str();
            return [args]() { return RunDemo(*args); };
          }};
}

}  // namespace endoscale::app
