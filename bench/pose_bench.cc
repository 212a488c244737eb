// Accuracy and speed of `endoscale pose` in one run (PoseLib style): for each input kind, the
// time per 640x512 frame of EstimateInstrumentPoses, its success rate and its errors against
// the analytic generator's ground truth, over the same seeded scenes.
//
//   build/bench/pose_bench [--benchmark_filter=...] [--scenes=N]
//
// One thread: the per-frame solver is single-threaded (OpenCV's own threads are set to 1).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstring>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "endoscale/eval/pose_errors.h"
#include "endoscale/pipeline/instrument_pose.h"
#include "endoscale/synth/analytic_scene.h"

namespace {

using namespace endoscale;

int g_scenes = 100;

struct Case {
  AnalyticScene scene;
  cv::Mat mask;
  cv::Mat image;
};

std::vector<Case> MakeCases(bool distortion, bool binary, bool image) {
  std::vector<Case> cases;
  RandomSceneOptions options;
  options.distortion = distortion;
  for (int i = 0; i < g_scenes; ++i) {
    Case c;
    c.scene = RandomAnalyticScene(options, 1000003ULL + i);
    RenderOptions render;
    render.render_image = image;
    const RenderedFrame frame = RenderAnalyticScene(c.scene, render);
    c.mask = binary ? cv::Mat((frame.labels > 0) / 255) : frame.labels;
    c.image = frame.image;
    cases.push_back(std::move(c));
  }
  return cases;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

void BM_Pose(benchmark::State& state, bool distortion, bool binary, bool image) {
  cv::setNumThreads(1);
  const std::vector<Case> cases = MakeCases(distortion, binary, image);
  size_t i = 0;
  for (auto _ : state) {
    const Case& c = cases[i++ % cases.size()];
    benchmark::DoNotOptimize(EstimateInstrumentPoses(c.mask, c.scene.camera, c.image));
  }
  // Accuracy over every scene once (outside the timed loop).
  std::vector<double> angle, ori_x, ori_y, tx, ty, tz;
  for (const Case& c : cases) {
    const PoseEstimate e = EstimateInstrumentPoses(c.mask, c.scene.camera, c.image);
    const InstrumentModel& truth = c.scene.instruments.front();
    if (e.instruments.empty() || e.instruments.front().status != Status::kOk ||
        !e.instruments.front().tip_cam) {
      continue;
    }
    const auto& p = e.instruments.front();
    const PoseErrors err =
        ComputePoseErrors(p.axis.direction, *p.tip_cam, truth.axis_direction_cam, truth.tip_cam);
    angle.push_back(err.angle_deg);
    ori_x.push_back(err.ori_x_deg);
    ori_y.push_back(err.ori_y_deg);
    tx.push_back(err.tip_abs_mm.x());
    ty.push_back(err.tip_abs_mm.y());
    tz.push_back(err.tip_abs_mm.z());
  }
  auto mean = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return v.empty() ? 0 : s / v.size();
  };
  state.counters["success"] = static_cast<double>(angle.size()) / cases.size();
  state.counters["angle_med_deg"] = Median(angle);
  state.counters["oriX_deg"] = mean(ori_x);
  state.counters["oriY_deg"] = mean(ori_y);
  state.counters["tip_dx_mm"] = mean(tx);
  state.counters["tip_dy_mm"] = mean(ty);
  state.counters["tip_dz_mm"] = mean(tz);
}

}  // namespace

BENCHMARK_CAPTURE(BM_Pose, labels, false, false, false)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Pose, labels_distortion, true, false, false)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Pose, binary, false, true, false)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Pose, labels_image, false, false, true)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Pose, labels_image_distortion, true, false, true)
    ->Unit(benchmark::kMillisecond);

int main(int argc, char** argv) {
  std::vector<char*> rest;
  for (int i = 0; i < argc; ++i) {
    if (std::strncmp(argv[i], "--scenes=", 9) == 0) {
      g_scenes = std::max(1, std::atoi(argv[i] + 9));
    } else {
      rest.push_back(argv[i]);
    }
  }
  int n = static_cast<int>(rest.size());
  benchmark::Initialize(&n, rest.data());
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
