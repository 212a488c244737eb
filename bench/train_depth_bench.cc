// Throughput of one Monodepth2 training step (depth + pose networks forward and backward, the
// losses at 4 scales, an Adam update) on random tensors: samples per second. Driven by
// bench/train_depth_bench.py, which times the same step in python3-torch in the same run.
//
//   train_depth_bench [--width 320 --height 256] [--batch 4] [--steps 3] [--threads 0]
//                     [--device cpu|cuda|cuda:N] [--precision fp32|bf16] [--anchor]
#include <CLI/CLI.hpp>
#include <cstdio>
#include <string>

#include "endoscale/core/errors.h"
#include "endoscale/train/depth_training.h"

int main(int argc, char** argv) {
  CLI::App app("Monodepth2 training-step throughput");
  int width = 320, height = 256, batch = 4, steps = 3, threads = 0;
  std::string device = "cpu", precision = "fp32";
  bool anchored = false;
  app.add_option("--width", width)->capture_default_str();
  app.add_option("--height", height)->capture_default_str();
  app.add_option("--batch", batch)->capture_default_str();
  app.add_option("--steps", steps)->capture_default_str();
  app.add_option("--threads", threads, "0 = all cores")->capture_default_str();
  app.add_option("--device", device, "cpu, cuda, cuda:N (a CUDA build of LibTorch)")
      ->capture_default_str();
  app.add_option("--precision", precision, "fp32, bf16 (autocast of the networks) or auto")
      ->capture_default_str();
  app.add_flag("--anchor", anchored,
               "also run the anchor term's frozen depth networks (train depth --anchor-weight)");
  CLI11_PARSE(app, argc, argv);
  try {
    const double rate = endoscale::train::MeasureDepthTrainingThroughput(
        cv::Size(width, height), batch, steps, threads, device,
        endoscale::train::ParseTrainingPrecision(precision, device), anchored);
    std::printf("samples_per_second %.4f\n", rate);
  } catch (const endoscale::InputError& e) {
    std::fprintf(stderr, "train_depth_bench: %s\n", e.what());
    return 2;
  }
  return 0;
}
