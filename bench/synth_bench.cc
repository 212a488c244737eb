// Speed of the synthetic renderer at 640x512 (or --size) on this machine: frames per second of
// rendering (image + ground truth), of the ground truth alone, and of writing a frame in the
// dataset layout, each in one run so that their ratios hold on a noisy machine.
#include <benchmark/benchmark.h>

#include <filesystem>

#include "endoscale/io/files.h"
#include "endoscale/synth/endoscope_renderer.h"
#include "endoscale/synth/synth_dataset.h"

namespace endoscale {
namespace {

SynthSequenceOptions Options() {
  SynthSequenceOptions o;
  o.min_instruments = o.max_instruments = 2;
  o.smoke_probability = 0;
  return o;
}

void BM_RenderFrame(benchmark::State& state) {
  const SynthSequence sequence(Options(), 7);
  EndoscopeRenderOptions render;
  render.threads = static_cast<int>(state.range(0));
  const EndoscopeRenderer renderer(sequence, render);
  int frame = 0;
  for (auto _ : state) benchmark::DoNotOptimize(renderer.Render(frame++ % 100));
  state.counters["fps"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RenderFrame)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_RenderGroundTruthOnly(benchmark::State& state) {
  const SynthSequence sequence(Options(), 7);
  EndoscopeRenderOptions render;
  render.render_image = false;
  const EndoscopeRenderer renderer(sequence, render);
  int frame = 0;
  for (auto _ : state) benchmark::DoNotOptimize(renderer.Render(frame++ % 100));
  state.counters["fps"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RenderGroundTruthOnly)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_WriteFrame(benchmark::State& state) {
  const SynthSequence sequence(Options(), 7);
  const EndoscopeRenderer renderer(sequence);
  const RenderedFrame frame = renderer.Render(0);
  const std::string dir =
      (std::filesystem::temp_directory_path() / "endoscale_synth_bench").string();
  std::filesystem::create_directories(dir);
  for (auto _ : state) {
    WriteImageAtomic(dir + "/000000.png", frame.image);
    WriteImageAtomic(dir + "/000000.depth.tiff", frame.depth_mm);
    WriteImageAtomic(dir + "/000000.mask.png", frame.labels);
    WriteImageAtomic(dir + "/000000.instances.png", frame.instance_ids);
    WriteFileAtomic(dir + "/000000.json", FrameTruthJson(sequence.State(0)));
  }
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_WriteFrame)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace endoscale

BENCHMARK_MAIN();
