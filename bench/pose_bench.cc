// Accuracy and speed of `endoscale pose` in one run (PoseLib style): for each input kind, the
// time per 640x512 frame of EstimateInstrumentPoses, its success rate and its errors against
// the analytic generator's ground truth, over the same seeded scenes. "color_segmented": the
// mask is the colour segmenter's prediction on the rendered image, its edges refined on it.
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

#include "endoscale/core/statistics.h"
#include "endoscale/metrics/pose_errors.h"
#include "endoscale/segmentation/color_segmenter.h"
#include "endoscale/pose/instrument_pose.h"
#include "endoscale/synth/analytic_scene.h"

namespace {

using namespace endoscale;

int g_scenes = 100;

struct Case {
  AnalyticScene scene;
  cv::Mat mask;
  cv::Mat image;
};

enum class MaskSource { kLabels, kBinary, kColorSegmented };

std::vector<Case> MakeCases(bool distortion, MaskSource source, bool image) {
  std::vector<Case> cases;
  RandomSceneOptions options;
  options.distortion = distortion;
  for (int i = 0; i < g_scenes; ++i) {
    Case c;
    c.scene = RandomAnalyticScene(options, 1000003ULL + i);
    RenderOptions render;
    render.render_image = image || source == MaskSource::kColorSegmented;
    const RenderedFrame frame = RenderAnalyticScene(c.scene, render);
    switch (source) {
      case MaskSource::kLabels:
        c.mask = frame.labels;
        break;
      case MaskSource::kBinary:
        c.mask = cv::Mat((frame.labels > 0) / 255);
        break;
      case MaskSource::kColorSegmented:  // predicted: the edges are refined on the image
        c.mask = SegmentInstrumentsByColor(frame.image);
        break;
    }
    c.image = image ? frame.image : cv::Mat();
    cases.push_back(std::move(c));
  }
  return cases;
}

double MedianOrZero(const std::vector<double>& v) { return v.empty() ? 0 : Median(v); }

void BM_Pose(benchmark::State& state, bool distortion, MaskSource source, bool image) {
  cv::setNumThreads(1);
  const std::vector<Case> cases = MakeCases(distortion, source, image);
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
  state.counters["angle_med_deg"] = MedianOrZero(angle);
  state.counters["oriX_deg"] = mean(ori_x);
  state.counters["oriY_deg"] = mean(ori_y);
  state.counters["tip_dx_mm"] = mean(tx);
  state.counters["tip_dy_mm"] = mean(ty);
  state.counters["tip_dz_mm"] = mean(tz);
}

}  // namespace

constexpr auto kLabels = MaskSource::kLabels;
constexpr auto kBinary = MaskSource::kBinary;
constexpr auto kColor = MaskSource::kColorSegmented;

BENCHMARK_CAPTURE(BM_Pose, labels, false, kLabels, false)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Pose, labels_distortion, true, kLabels, false)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Pose, binary, false, kBinary, false)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Pose, labels_image, false, kLabels, true)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Pose, labels_image_distortion, true, kLabels, true)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Pose, color_segmented, false, kColor, true)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Pose, color_segmented_distortion, true, kColor, true)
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
