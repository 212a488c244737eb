// Segmentation quality over a split of a dataset in `endoscale synth`'s layout: for the colour
// segmenter and (with --lite W) the lite U-Net, the instrument-vs-tissue IoU and, for the
// lite U-Net, the IoU of each part class, summed over the split's frames; and the time per
// frame. The colour segmenter has no shaft class: its shaft IoU is that of the shaft the
// binary pose solver finds on its mask with the image (ShaftPixels). Development tool for the
// model card and docs/results.md.
//
//   build/bench/segment_dataset_quality DATASET [--split test] [--lite WEIGHTS]
//   (the lite U-Net twice: in fp32 and in bf16, rows "lite" and "lite bf16")
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "endoscale/core/calibration_io.h"
#include "endoscale/core/timing.h"
#include "endoscale/pose/instrument_pose.h"
#include "endoscale/segmentation/segmenter.h"
#include "endoscale/synth/synth_dataset.h"

int main(int argc, char** argv) {
  using namespace endoscale;
  namespace fs = std::filesystem;
  if (argc < 2) {
    std::fprintf(stderr,
                 "usage: segment_dataset_quality DATASET [--split test] [--lite WEIGHTS]\n");
    return 2;
  }
  const std::string data = argv[1];
  std::string split = "test", lite;
  for (int i = 2; i + 1 < argc; ++i) {
    if (!std::strcmp(argv[i], "--split"))
      split = argv[++i];
    else if (!std::strcmp(argv[i], "--lite"))
      lite = argv[++i];
  }
  const std::vector<std::string> sequences = ReadSplit(data, split);
  std::vector<std::pair<std::string, std::unique_ptr<Segmenter>>> segmenters;
  segmenters.emplace_back("color", MakeSegmenter({}));
  if (!lite.empty()) {
    SegmenterOptions o;
    o.name = "lite";
    o.weights = lite;
    segmenters.emplace_back("lite", MakeSegmenter(o));
    o.bfloat16 = true;
    segmenters.emplace_back("lite bf16", MakeSegmenter(o));
  }
  for (auto& [name, segmenter] : segmenters) {
    double tool_i = 0, tool_u = 0, ms = 0, shaft_i = 0, shaft_u = 0;
    double part_i[4] = {0, 0, 0, 0}, part_u[4] = {0, 0, 0, 0};
    int frames = 0;
    for (const std::string& sequence : sequences) {
      const fs::path dir = fs::path(data) / sequence;
      const Camera camera = LoadCamera((dir / "camera.yaml").string());
      for (const std::string& stem : SequenceFrameStems(dir.string())) {
        const cv::Mat image = cv::imread((dir / (stem + ".png")).string());
        const cv::Mat truth =
            cv::imread((dir / (stem + ".mask.png")).string(), cv::IMREAD_UNCHANGED);
        const auto start = std::chrono::steady_clock::now();
        const Segmentation seg = segmenter->Segment(image);
        ms += MsSince(start);
        const cv::Mat predicted_tool = seg.labels > 0, true_tool = truth > 0;
        tool_i += cv::countNonZero(predicted_tool & true_tool);
        tool_u += cv::countNonZero(predicted_tool | true_tool);
        if (name == "color") {
          const cv::Mat shaft =
              ShaftPixels(EstimateInstrumentPoses(seg.labels, camera, image), camera);
          shaft_i += cv::countNonZero(shaft & (truth == 1));
          shaft_u += cv::countNonZero(shaft | (truth == 1));
        } else {
          for (int c = 0; c < 4; ++c) {
            part_i[c] += cv::countNonZero((seg.labels == c) & (truth == c));
            part_u[c] += cv::countNonZero((seg.labels == c) | (truth == c));
          }
        }
        ++frames;
      }
    }
    std::printf("%-6s %d frames of '%s': instrument IoU %.3f", name.c_str(), frames, split.c_str(),
                tool_i / tool_u);
    if (name == "color") {
      std::printf(", shaft IoU (binary pose solver's shaft) %.3f", shaft_i / shaft_u);
    } else {
      std::printf(", parts IoU background %.3f shaft %.3f wrist %.3f jaws %.3f",
                  part_i[0] / part_u[0], part_i[1] / part_u[1], part_i[2] / part_u[2],
                  part_i[3] / part_u[3]);
    }
    std::printf(", %.1f ms/frame\n", ms / frames);
  }
  return 0;
}
