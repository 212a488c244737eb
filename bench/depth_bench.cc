// Speed of the relative-depth network and of the fusion, in one run (run it through
// bench/depth_bench.py, which also times python3-torch eager on the same weights and prints
// the ratios). Variants:
//   plain      batch norm applied as such, NCHW: LibTorch doing what PyTorch eager does
//   folded     batch norm folded into the convolutions (NCHW)
//   nhwc       channels-last (oneDNN's preferred layout), batch norm as such
//   optimized  both
//   bf16       optimized, in bfloat16 (fast on CPUs with AVX512-BF16 / AMX)
//   int8       optimized, the encoder in int8 (only where DIR has its int8_ranges.json)
//
//   build/bench/depth_bench --weights=DIR [--threads=N] [--benchmark_format=json]
#include <benchmark/benchmark.h>

#include <cstring>
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "endoscale/depth/depth_estimator.h"
#include "endoscale/depth/guided_fusion.h"
#include "endoscale/depth/int8_calibration.h"
#include "endoscale/depth/relative_depth.h"

namespace {

using namespace endoscale;

std::string g_weights;
int g_threads = 0;

cv::Mat TestImage(cv::Size size) {
  cv::Mat bgr(size, CV_8UC3);
  cv::RNG rng(3);
  rng.fill(bgr, cv::RNG::UNIFORM, 0, 255);
  return bgr;
}

RelativeDepthOptions Variant(const std::string& name) {
  RelativeDepthOptions o;
  o.threads = g_threads;
  o.fold_batchnorm = name != "plain" && name != "nhwc";
  o.channels_last = name != "plain" && name != "folded";
  o.precision = name == "bf16"   ? InferencePrecision::kBFloat16
                : name == "int8" ? InferencePrecision::kInt8
                                 : InferencePrecision::kFloat32;
  return o;
}

void BM_Forward(benchmark::State& state, std::string variant, cv::Size size) {
  const auto model = LoadRelativeDepthModel(g_weights, Variant(variant));
  const cv::Mat image = TestImage(size);
  model->Predict({image}, size);  // warm-up: oneDNN primitives are created on first use
  for (auto _ : state) benchmark::DoNotOptimize(model->Predict({image}, size));
}

// The paper's pair: 320x256 and 480x384 passes plus the guided filter, output at 640x512.
void BM_FusedPair(benchmark::State& state, std::string variant) {
  const auto model = LoadRelativeDepthModel(g_weights, Variant(variant));
  const cv::Mat image = TestImage({640, 512});
  DepthEstimatorOptions options;
  options.fuse_size = {480, 384};
  EstimateRelativeDepth(*model, image, options);
  for (auto _ : state) benchmark::DoNotOptimize(EstimateRelativeDepth(*model, image, options));
}

// Start-up: the model loaded and prepared (read, checked, converted, folded), then its first
// pass at 320x256, in which oneDNN creates and compiles its primitives.
void BM_LoadAndFirstPass(benchmark::State& state, std::string variant) {
  const cv::Mat image = TestImage({320, 256});
  for (auto _ : state) {
    const auto model = LoadRelativeDepthModel(g_weights, Variant(variant));
    benchmark::DoNotOptimize(model->Predict({image}, {320, 256}));
  }
}

void BM_Load(benchmark::State& state, std::string variant) {
  for (auto _ : state)
    benchmark::DoNotOptimize(LoadRelativeDepthModel(g_weights, Variant(variant)));
}

void BM_GuidedFusion(benchmark::State& state) {
  cv::Mat low(256, 320, CV_32F), high(384, 480, CV_32F);
  cv::randu(low, 0.1, 1.0);
  cv::randu(high, 0.1, 1.0);
  for (auto _ : state) benchmark::DoNotOptimize(FuseMultiResolution(low, high, {}));
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--weights=", 10) == 0) g_weights = argv[i] + 10;
    if (std::strncmp(argv[i], "--threads=", 10) == 0) g_threads = std::atoi(argv[i] + 10);
  }
  cv::setNumThreads(1);  // the guided filter is timed on one core
  benchmark::RegisterBenchmark("GuidedFusion/480x384", BM_GuidedFusion)
      ->Unit(benchmark::kMillisecond);
  if (!g_weights.empty()) {
    std::vector<std::string> variants = {"plain", "folded", "nhwc", "optimized", "bf16"};
    if (std::filesystem::exists(g_weights + "/" + kInt8RangesFile)) variants.push_back("int8");
    for (const std::string& variant : variants) {
      for (const cv::Size size : {cv::Size(320, 256), cv::Size(480, 384), cv::Size(640, 512)}) {
        const std::string name = "Forward/" + variant + "/" + std::to_string(size.width) + "x" +
                                 std::to_string(size.height);
        benchmark::RegisterBenchmark(name.c_str(), BM_Forward, variant, size)
            ->Unit(benchmark::kMillisecond)
            ->MinTime(1.0);
      }
      benchmark::RegisterBenchmark(("FusedPair/" + variant).c_str(), BM_FusedPair, variant)
          ->Unit(benchmark::kMillisecond)
          ->MinTime(1.0);
      benchmark::RegisterBenchmark(("Load/" + variant).c_str(), BM_Load, variant)
          ->Unit(benchmark::kMillisecond);
      benchmark::RegisterBenchmark(("LoadAndFirstPass/" + variant).c_str(), BM_LoadAndFirstPass,
                                   variant)
          ->Unit(benchmark::kMillisecond);
    }
  }
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
