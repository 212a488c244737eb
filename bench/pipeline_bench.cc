// The whole per-frame pipeline at 640x512, stage by stage, against the two network passes
// alone, and the process's memory over many frames (it must stay flat).
//
//   build/bench/pipeline_bench --weights=DIR [--frames=1000] [--threads=N] [--precision=fp32|bf16]
//
// One frame of the analytic generator is processed again and again (its image, its true mask);
// outputs are encoded to memory as `run` would write them (TIFF, PNG, overlay PNG, JSON), so the
// disk's speed does not enter.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "endoscale/core/timing.h"
#include "endoscale/depth/depth_estimator.h"
#include "endoscale/run/frame_outputs.h"
#include "endoscale/run/metric_depth.h"
#include "endoscale/synth/analytic_scene.h"

namespace {

using namespace endoscale;
using Clock = std::chrono::steady_clock;

double ResidentMb() {
  std::ifstream statm("/proc/self/statm");
  long pages = 0, resident = 0;
  statm >> pages >> resident;
  return resident * static_cast<double>(sysconf(_SC_PAGESIZE)) / (1024.0 * 1024.0);
}

}  // namespace

int main(int argc, char** argv) {
  std::string weights;
  int frames = 1000, threads = 0;
  std::string precision = "fp32";
  for (int i = 1; i < argc; ++i) {
    if (!std::strncmp(argv[i], "--weights=", 10)) weights = argv[i] + 10;
    if (!std::strncmp(argv[i], "--frames=", 9)) frames = std::atoi(argv[i] + 9);
    if (!std::strncmp(argv[i], "--threads=", 10)) threads = std::atoi(argv[i] + 10);
    if (!std::strncmp(argv[i], "--precision=", 12)) precision = argv[i] + 12;
  }
  if (weights.empty() || frames < 2) {
    std::fprintf(stderr, "usage: pipeline_bench --weights=DIR [--frames=N] [--threads=N]\n");
    return 2;
  }
  const AnalyticScene scene = RandomAnalyticScene({}, 1000003);
  RenderOptions render;
  render.supersampling = 2;
  const RenderedFrame frame = RenderAnalyticScene(scene, render);

  RelativeDepthOptions model_options;
  model_options.threads = threads;
  model_options.precision =
      precision == "bf16" ? InferencePrecision::kBFloat16 : InferencePrecision::kFloat32;
  const auto model = LoadRelativeDepthModel(weights, model_options);
  DepthEstimatorOptions depth_options;
  depth_options.fuse_size = {480, 384};

  std::map<std::string, double> total;
  ScaleTracker tracker;
  double network_only = 0;
  double rss_first = 0, rss_max = 0;
  const int warmup = 3;
  for (int i = 0; i < frames + warmup; ++i) {
    const bool counted = i >= warmup;
    const auto t_frame = Clock::now();
    auto t = Clock::now();
    const DepthEstimate relative = EstimateRelativeDepth(*model, frame.image, depth_options);
    const double net = MsSince(t);
    t = Clock::now();
    const FrameScale fs = SolveFrameScale(frame.labels, cv::Mat(), relative.values,
                                          DepthSpace::kInverseDepth, scene.camera);
    const double pose = MsSince(t);
    t = Clock::now();
    const TrackedScale tracked = tracker.Update(fs.fit);
    // Random weights rarely give a usable fit; the metric map is timed with a fixed one then.
    ScaleFit timing_fit;
    timing_fit.eta = 1;
    const cv::Mat depth = ApplyScale(
        relative.values, tracked.source == ScaleSource::kNone ? timing_fit : tracked.fit, 300);
    const double apply = MsSince(t);
    t = Clock::now();
    std::vector<uchar> bytes;
    cv::imencode(".tiff", depth, bytes, {cv::IMWRITE_TIFF_COMPRESSION, 1});
    cv::imencode(".png", ColorizeDepth(depth), bytes);
    cv::imencode(".png", DrawOverlay(frame.image, fs.poses, scene.camera, "bench"), bytes);
    const double outputs = MsSince(t);
    const double whole = MsSince(t_frame);
    if (!counted) continue;
    total["network passes"] += net - relative.fusion_ms;
    total["fusion"] += relative.fusion_ms;
    total["pose and scale fit"] += pose;
    total["scale filter + metric map"] += apply;
    total["outputs (encode)"] += outputs;
    total["whole frame"] += whole;
    network_only += net - relative.fusion_ms;
    const double rss = ResidentMb();
    if (i == warmup) rss_first = rss;
    rss_max = std::max(rss_max, rss);
    if ((i - warmup + 1) % 100 == 0) {
      std::fprintf(stderr, "  frame %d: resident %.1f MB\n", i - warmup + 1, rss);
    }
  }
  std::printf("pipeline per frame at 640x512 (network %s, pair 320x256 + 480x384, %d frames):\n",
              precision.c_str(), frames);
  for (const auto& [stage, ms] : total)
    std::printf("  %-28s %8.2f ms\n", stage.c_str(), ms / frames);
  std::printf("  whole / network passes      %8.3f   (target <= 1.25)\n",
              total["whole frame"] / network_only);
  std::printf("  resident memory: %.1f MB after the first frame, %.1f MB at most (+%.1f MB)\n",
              rss_first, rss_max, rss_max - rss_first);
  return 0;
}
