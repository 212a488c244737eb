#include <CLI/CLI.hpp>
#include <chrono>
#include <iostream>
#include <opencv2/imgcodecs.hpp>

#include "commands.h"
#include "endoscale/core/errors.h"
#include "endoscale/core/timing.h"
#include "endoscale/depth/relative_depth.h"
#include "endoscale/io/files.h"
#include "endoscale/io/npy.h"
#include "endoscale/io/output_folder.h"
#include "endoscale/segmentation/segmenter.h"

namespace endoscale::app {
namespace {

struct SegmentArgs {
  std::string input, output, scores;
  std::string head = "parts", precision = "fp32";
  bool no_field_stop = false;
  SegmenterOptions segmenter;
};

int RunSegment(SegmentArgs& a) {
  a.segmenter.head = ParseSegmentationHead(a.head);
  a.segmenter.field_stop.enabled = !a.no_field_stop;
  // The depth network's rule (ParseInferencePrecision): auto takes bf16 where this CPU runs it
  // natively, and a named bf16 under a oneDNN ISA cap is refused with the reason instead of
  // failing inside oneDNN. (CLI11 has already refused int8: the segmenters have no int8 path.)
  a.segmenter.bfloat16 = ParseInferencePrecision(a.precision, "--precision", a.segmenter.device) ==
                         InferencePrecision::kBFloat16;
  if (!a.scores.empty() && a.segmenter.name == "color") {
    throw InputError("--scores",
                     "the colour segmenter has no scores (use a network: --segmenter unet11, "
                     "unet16, albunet, linknet34 or lite)");
  }
  CheckOutputIsNotAnInput(a.output, {a.input, a.segmenter.weights});
  if (!a.scores.empty()) CheckOutputIsNotAnInput(a.scores, {a.input, a.segmenter.weights});
  const auto segmenter = MakeSegmenter(a.segmenter);
  const cv::Mat image = ReadImageFile(a.input, cv::IMREAD_COLOR);
  const auto start = std::chrono::steady_clock::now();
  const Segmentation seg = segmenter->Segment(image);
  const double ms = MsSince(start);
  WriteImageAtomic(a.output, seg.labels);
  if (!a.scores.empty()) WriteNpy(a.scores, seg.scores);
  std::cerr << segmenter->Describe() << ": " << cv::countNonZero(seg.labels)
            << " instrument pixels in " << ms << " ms; wrote " << a.output
            << (a.scores.empty() ? "" : " and " + a.scores) << "\n";
  return 0;
}

}  // namespace

Command SegmentCommand() {
  return {
      "segment", "instrument label mask of an image (colour classifier, UNet11 or the lite U-Net)",
      [](CLI::App& sub) -> std::function<int()> {
        auto a = std::make_shared<SegmentArgs>();
        sub.add_option("--input", a->input, "the image")->required();
        sub.add_option(
               "--output", a->output,
               "the mask PNG (labels of docs/DESIGN.md: 0 tissue, 1 shaft, 2 wrist, 3 jaws)")
            ->required();
        sub.add_option("--segmenter", a->segmenter.name,
                       "color (default), lite, or a checkpoint of unet11, unet16, albunet, "
                       "linknet34 (robot-surgery-segmentation / TernausNet)")
            ->check(CLI::IsMember({"color", "unet11", "unet16", "albunet", "linknet34", "lite"}));
        sub.add_option("--weights", a->segmenter.weights,
                       "unet11 .. linknet34: the checkpoint as its training saved it; lite: "
                       "weights (default: the shipped model)");
        sub.add_option("--head", a->head,
                       "the network's head: binary, parts, instruments (1, 4, 8 classes)")
            ->check(CLI::IsMember({"binary", "parts", "instruments"}))
            ->capture_default_str();
        sub.add_option("--scores", a->scores,
                       "the network's raw output as .npy (classes, H, W) at its input size: the "
                       "logit (binary) or log-softmax");
        sub.add_option("--threads", a->segmenter.threads, "threads, 0 = all cores");
        sub.add_option("--precision", a->precision,
                       "the network's precision: fp32, bf16 (fast on CPUs with AVX512-BF16 or "
                       "AMX), or auto (bf16 on such a CPU, else fp32)")
            ->check(CLI::IsMember({"auto", "fp32", "bf16"}))
            ->capture_default_str();
        sub.add_option("--device", a->segmenter.device, "cpu, cuda, cuda:N");
        sub.add_flag("--no-field-stop", a->no_field_stop,
                     "take the view as full-frame: do not look for the lens's field stop (else "
                     "nothing outside it is labelled), as run --no-field-stop");
        return [a] { return RunSegment(*a); };
      }};
}

}  // namespace endoscale::app
