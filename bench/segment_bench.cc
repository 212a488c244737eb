// The segmentation networks' speed in C++ (run it through bench/segment_bench.py, which times
// PyTorch eager on the same weights in the same run and prints the ratios). Each forward
// includes the pre- and post-processing a frame gets (resize, normalisation, arg max).
//
//   build/bench/segment_bench --network=unet11|unet16|albunet|linknet34 --weights=FILE.pt
//                             [--head=parts] [--threads=N] [--bf16] [--benchmark_format=json]
#include <benchmark/benchmark.h>

#include <cstring>
#include <opencv2/core.hpp>
#include <string>

#include "endoscale/segmentation/segmenter.h"

namespace {

using namespace endoscale;

SegmenterOptions g_options;

void BM_Segment(benchmark::State& state, cv::Size size) {
  const auto segmenter = MakeSegmenter(g_options);
  cv::Mat bgr(size, CV_8UC3);
  cv::RNG(3).fill(bgr, cv::RNG::UNIFORM, 0, 255);
  segmenter->Segment(bgr);  // warm-up
  for (auto _ : state) benchmark::DoNotOptimize(segmenter->Segment(bgr));
}

}  // namespace

int main(int argc, char** argv) {
  g_options.name = "unet11";
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--network=", 10) == 0) g_options.name = argv[i] + 10;
    if (std::strncmp(argv[i], "--weights=", 10) == 0) g_options.weights = argv[i] + 10;
    if (std::strncmp(argv[i], "--head=", 7) == 0)
      g_options.head = ParseSegmentationHead(argv[i] + 7);
    if (std::strncmp(argv[i], "--threads=", 10) == 0) g_options.threads = std::atoi(argv[i] + 10);
    if (std::strcmp(argv[i], "--bf16") == 0) g_options.bfloat16 = true;
  }
  if (!g_options.weights.empty()) {
    for (const cv::Size size : {cv::Size(320, 256), cv::Size(640, 512)}) {
      const std::string name = g_options.name + "/" + std::to_string(size.width) + "x" +
                               std::to_string(size.height) + (g_options.bfloat16 ? "/bf16" : "");
      benchmark::RegisterBenchmark(name.c_str(), BM_Segment, size)
          ->Unit(benchmark::kMillisecond)
          ->MinTime(0.5);
    }
  }
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
