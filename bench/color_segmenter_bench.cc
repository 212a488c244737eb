// Accuracy and speed of the colour segmenter in one run, at 640x512: its instrument IoU on
// seeded rendered frames (two instruments, sensor noise) against their true labels, its time
// per frame on one and two OpenCV threads, and its disc morphology (binary_morphology.h)
// against cv::morphologyEx on the same masks, interleaved, with the pixels where they differ.
//
//   build/bench/color_segmenter_bench [--frames=N] [--repeats=R] [--image=PATH]
//
// --image adds a frame of your own (the EndoVis sample, say), resized to 640x512: time only.
// Times are the median over R repeats of each frame; the CPU is named with them, since an
// absolute time holds only for its hardware.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <numeric>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "endoscale/core/statistics.h"
#include "endoscale/core/timing.h"
#include "endoscale/perception/binary_morphology.h"
#include "endoscale/segmentation/color_segmenter.h"
#include "endoscale/synth/analytic_scene.h"

namespace {

using namespace endoscale;
using Clock = std::chrono::steady_clock;

std::string CpuModel() {
  std::ifstream cpuinfo("/proc/cpuinfo");
  for (std::string line; std::getline(cpuinfo, line);) {
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  }
  return "unknown CPU";
}

double Iou(const cv::Mat& a, const cv::Mat& b) {
  const int uni = cv::countNonZero(a | b);
  return uni == 0 ? 1.0 : cv::countNonZero(a & b) / static_cast<double>(uni);
}

// Median time of `repeats` calls of `f`.
template <typename F>
double MedianMs(int repeats, F&& f) {
  std::vector<double> times;
  for (int r = 0; r < repeats; ++r) {
    const auto start = Clock::now();
    f();
    times.push_back(MsSince(start));
  }
  return Median(times);
}

// A raw, noisy mask to clean up: the low-saturation pixels, as the segmenter's first step
// finds them (without its other tests).
cv::Mat LowSaturation(const cv::Mat& bgr) {
  cv::Mat hsv, mask;
  cv::cvtColor(bgr, hsv, cv::COLOR_BGR2HSV);
  cv::inRange(hsv, cv::Scalar(0, 0, 0), cv::Scalar(180, 56, 255), mask);
  return mask;
}

cv::Mat Disc(int radius) {
  return cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1));
}

}  // namespace

int main(int argc, char** argv) {
  int frames = 6, repeats = 50;
  std::string image_path;
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--frames=", 9) == 0) {
      frames = std::max(1, std::atoi(argv[i] + 9));
    } else if (std::strncmp(argv[i], "--repeats=", 10) == 0) {
      repeats = std::max(1, std::atoi(argv[i] + 10));
    } else if (std::strncmp(argv[i], "--image=", 8) == 0) {
      image_path = argv[i] + 8;
    } else {
      std::fprintf(stderr,
                   "usage: color_segmenter_bench [--frames=N] [--repeats=R] [--image=PATH]\n");
      return 2;
    }
  }
  RandomSceneOptions scene_options;
  scene_options.num_instruments = 2;
  RenderOptions render;
  render.supersampling = 2;
  render.noise_std = 2;
  std::vector<cv::Mat> images, truths;
  for (int f = 0; f < frames; ++f) {
    const RenderedFrame frame =
        RenderAnalyticScene(RandomAnalyticScene(scene_options, 2000000 + f), render);
    images.push_back(frame.image);
    truths.push_back(frame.labels > 0);
  }
  std::vector<std::string> names(frames, "rendered");
  if (!image_path.empty()) {
    cv::Mat image = cv::imread(image_path, cv::IMREAD_COLOR);
    if (image.empty()) {
      std::fprintf(stderr, "--image: cannot read %s\n", image_path.c_str());
      return 2;
    }
    cv::resize(image, image, cv::Size(640, 512), 0, 0, cv::INTER_AREA);
    images.push_back(image);
    names.push_back(image_path);
  }

  std::printf("colour segmenter at 640x512 on %s\n", CpuModel().c_str());
  std::vector<double> ious;
  for (int f = 0; f < frames; ++f)
    ious.push_back(Iou(SegmentInstrumentsByColor(images[f]), truths[f]));
  std::printf("instrument IoU on %d rendered frames: mean %.3f, min %.3f\n", frames,
              std::accumulate(ious.begin(), ious.end(), 0.0) / frames,
              *std::min_element(ious.begin(), ious.end()));

  for (int threads : {1, 2}) {
    cv::setNumThreads(threads);
    std::vector<double> rendered_ms;
    for (size_t f = 0; f < images.size(); ++f) {
      const double ms =
          MedianMs(repeats, [&] { cv::Mat m = SegmentInstrumentsByColor(images[f]); });
      if (static_cast<int>(f) < frames)
        rendered_ms.push_back(ms);
      else
        std::printf("  %d thread(s), %s: %.2f ms\n", threads, names[f].c_str(), ms);
    }
    std::printf("  %d thread(s), rendered frames: median %.2f ms, max %.2f ms\n", threads,
                Median(rendered_ms), *std::max_element(rendered_ms.begin(), rendered_ms.end()));
  }
  cv::setNumThreads(1);

  // The segmenter's clean-up at 640x512 (opening r = 2, closing r = 6), both ways in turn.
  std::vector<double> ours_ms, opencv_ms;
  int differing = 0;
  for (const cv::Mat& image : images) {
    const cv::Mat raw = LowSaturation(image);
    cv::Mat ours, theirs;
    for (int r = 0; r < repeats; ++r) {
      auto start = Clock::now();
      ours = raw.clone();
      OpenThenCloseDisk(ours, 2, 6);
      ours_ms.push_back(MsSince(start));
      start = Clock::now();
      cv::morphologyEx(raw, theirs, cv::MORPH_OPEN, Disc(2));
      cv::morphologyEx(theirs, theirs, cv::MORPH_CLOSE, Disc(6));
      opencv_ms.push_back(MsSince(start));
    }
    differing += cv::countNonZero(ours != theirs);
  }
  std::printf(
      "opening r=2 + closing r=6, one thread: bit-parallel %.3f ms, cv::morphologyEx "
      "%.3f ms (medians), ratio %.2fx; pixels that differ: %d\n",
      Median(ours_ms), Median(opencv_ms), Median(opencv_ms) / Median(ours_ms), differing);
  return differing == 0 ? 0 : 1;
}
