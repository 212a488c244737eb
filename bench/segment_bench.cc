// UNet11 forward speed in C++ (run it through bench/segment_bench.py, which times PyTorch eager
// on the same weights in the same run and prints the ratios).
//
//   build/bench/segment_bench --weights=UNET11.pt [--threads=N] [--benchmark_format=json]
#include <benchmark/benchmark.h>

#include <cstring>
#include <opencv2/core.hpp>
#include <string>

#include "endoscale/segmentation/segmenter.h"

namespace {

using namespace endoscale;

std::string g_weights;
int g_threads = 0;

void BM_Unet11(benchmark::State& state, cv::Size size) {
  SegmenterOptions options;
  options.name = "unet11";
  options.weights = g_weights;
  options.threads = g_threads;
  const auto segmenter = MakeSegmenter(options);
  cv::Mat bgr(size, CV_8UC3);
  cv::RNG(3).fill(bgr, cv::RNG::UNIFORM, 0, 255);
  segmenter->Segment(bgr);  // warm-up
  for (auto _ : state) benchmark::DoNotOptimize(segmenter->Segment(bgr));
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--weights=", 10) == 0) g_weights = argv[i] + 10;
    if (std::strncmp(argv[i], "--threads=", 10) == 0) g_threads = std::atoi(argv[i] + 10);
  }
  if (!g_weights.empty()) {
    for (const cv::Size size : {cv::Size(320, 256), cv::Size(640, 512)}) {
      const std::string name =
          "Unet11/" + std::to_string(size.width) + "x" + std::to_string(size.height);
      benchmark::RegisterBenchmark(name.c_str(), BM_Unet11, size)
          ->Unit(benchmark::kMillisecond)
          ->MinTime(1.0);
    }
  }
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
