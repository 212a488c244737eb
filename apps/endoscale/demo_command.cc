#include <CLI/CLI.hpp>
#include <algorithm>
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
#include "endoscale/core/models.h"
#include "endoscale/core/timing.h"
#include "endoscale/depth/relative_depth.h"
#include "endoscale/eval/depth_evaluation.h"
#include "endoscale/eval/pose_protocol.h"
#include "endoscale/io/files.h"
#include "endoscale/io/output_folder.h"
#include "endoscale/metrics/pose_errors.h"
#include "endoscale/pose/pose_record.h"
#include "endoscale/run/frame_outputs.h"
#include "endoscale/run/run_pipeline.h"
#include "endoscale/segmentation/segmenter.h"
#include "endoscale/synth/analytic_scene.h"
#include "endoscale/synth/synth_dataset.h"

namespace endoscale::app {

namespace {

struct DemoArgs {
  std::string output = "endoscale-demo";
  int scenes = 20;
  int frames = 12;
  uint64_t seed = 1;
  bool overwrite = false;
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
    FrameRecord record = PoseFrameRecord(std::string(stem) + ".png", estimate, {});
    record.ground_truth.emplace();
    for (const auto& m : scene.instruments) {
      TrueInstrumentRecord truth;
      truth.tip_mm = m.tip_cam;
      truth.axis_direction = m.axis_direction_cam;
      truth.radius_mm = m.shaft_radius_mm;
      record.ground_truth->push_back(truth);
    }
    WriteFileAtomic(base + ".pose.json", RecordText(record));
    WriteImageAtomic(base + ".overlay.png",
                     DrawOverlay(frame.image, estimate, scene.camera, std::string(stem)));
  }
}

// A rendered sequence (`endoscale synth`'s renderer and layout) run through the whole pipeline
// with the shipped models (the lite U-Net segmenter, the Monodepth2 depth model) and
// evaluated against its ground truth as `endoscale eval` does.
void RunSequenceDemo(const DemoArgs& args, const std::filesystem::path& out) {
  namespace fs = std::filesystem;
  const fs::path dir = out / "sequence";
  SynthDatasetOptions data;
  data.out_dir = (dir / "data").string();
  data.sequences = 1;
  data.frames = args.frames;
  data.seed = args.seed;
  data.sequence.min_instruments = 1;
  data.sequence.max_instruments = 2;
  const auto render_start = std::chrono::steady_clock::now();
  const SynthDatasetSummary written = WriteSynthDataset(data);
  const double render_s = MsSince(render_start) / 1000;
  const fs::path frames = dir / "data" / written.train.front();

  RunOptions run;
  run.input = frames.string();
  run.camera_path = (frames / "camera.yaml").string();
  run.output_dir = (dir / "output").string();
  run.weights.clear();                                            // the shipped depth model
  run.model.precision = ParseInferencePrecision("auto", "demo");  // as `run`'s default
  // The shipped lite U-Net when it is there: on rendered frames it solves twice the
  // instruments the colour segmenter does (docs/results.md); `run`'s default stays the colour
  // one, which is what works on real images.
  const bool lite = !ShippedSegmenterWeights().empty();
  run.segmenter.name = lite ? "lite" : "color";
  run.ply = true;
  run.ply_stride = 4;
  run.verbosity = Verbosity::kQuiet;
  const RunSummary summary = RunPipeline(run, std::cerr);
  const DepthEvaluation e =
      EvaluateDepth(MatchDepthFiles(run.output_dir, frames.string()), /*max_depth_mm=*/150);

  std::printf(
      "Metric depth on a %d-frame rendered sequence (640x512, %s; %.1f s to render), the\n"
      "%s segmenter and the shipped depth model (%s), both trained on synthetic scenes only:\n",
      args.frames, written.train.front().c_str(), render_s, lite ? "shipped lite U-Net" : "colour",
      ShippedDepthWeights().c_str());
  std::printf("  frames: %d with their own scale, %d carried, %d without, %d failed\n",
              summary.frames_with_scale, summary.frames_carried, summary.frames_without_scale,
              summary.frames_failed);
  std::printf(
      "  metric (the recovered scale): Abs Rel %.4f  RMSE %.2f mm  MAE %.2f mm  d<1.25 %.3f\n",
      e.metric.mean.abs_rel, e.metric.mean.rmse, e.metric.mean.mae, e.metric.mean.a1);
  std::printf(
      "  median-scaled: Abs Rel %.4f  d<1.25 %.3f; scale factor median(gt)/median(pred) "
      "%.4f +- %.4f\n",
      e.median_scaled.mean.abs_rel, e.median_scaled.mean.a1, e.ratio_mean, e.ratio_std);
  double log_std_sum = 0;
  int scaled = 0;
  std::string model;
  for (const RunFrameRow& r : summary.rows) {
    if (r.scale_source == ScaleSource::kNone || r.status == FrameStatus::kError) continue;
    log_std_sum += r.log_std;
    if (r.scale_model) model = ToString(*r.scale_model);
    ++scaled;
  }
  if (scaled > 0) {
    std::printf(
        "  scale model: %s; its reported uncertainty (1 sigma, mean over frames): %.1f %%\n",
        model.c_str(), 100 * log_std_sum / scaled);
  }
  std::printf("  unknown: %.1f %% of the valid ground truth\n", 100 * e.unknown_fraction);
  std::printf(
      "  instrument pose (%d matched, %d missed): Ori X %.2f  Ori Y %.2f deg; tip %.2f / %.2f / "
      "%.2f mm\n",
      e.pose.instruments, e.pose.missed, e.pose.ori_x, e.pose.ori_y, e.pose.tip_x, e.pose.tip_y,
      e.pose.tip_z);
  const double frame_count = std::max<size_t>(1, summary.rows.size());
  std::printf(
      "  time per frame (ms): %.1f wall clock; stages, which overlap (a frame is written\n"
      "  while the next is computed):",
      summary.frames_wall_ms / frame_count);
  for (const auto& [stage, ms] : summary.mean_stage_ms) std::printf(" %s %.1f", stage.c_str(), ms);
  std::printf(
      "\n  Paper (real data, its recovered scale): scale 0.959 +- 0.043, Abs Rel 0.110.\n\n");
  std::printf(
      "wrote %s/ (data/: images, labels, depth, truth; output/: depth TIFF/PNG, overlays, JSON\n"
      "records, PLY point clouds, summary.json / summary.csv)\n",
      dir.string().c_str());
}

int RunDemo(const DemoArgs& args) {
  if (args.scenes < 1) throw InputError("--scenes", "must be >= 1");
  if (args.frames < 4) throw InputError("--frames", "must be >= 4");
  const std::filesystem::path out(args.output);
  PrepareOutputFolder(out.string(), "demo", {}, args.overwrite);
  std::cout << "endoscale demo: metric depth and instrument pose on synthetic endoscope frames\n"
            << "with known truth\n\n";
  const auto start = std::chrono::steady_clock::now();
  RunSequenceDemo(args, out);
  std::cout << "\nInstrument pose alone, from masks (and images), on random analytic scenes:\n";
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
            sub.add_option("--frames", args->frames, "frames of the metric-depth sequence (>= 4)")
                ->capture_default_str();
            sub.add_flag("--overwrite", args->overwrite,
                         "write into a non-empty folder that demo did not write");
            return [args]() { return RunDemo(*args); };
          }};
}

}  // namespace endoscale::app
