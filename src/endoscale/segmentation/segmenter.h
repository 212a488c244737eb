#pragma once

// Instrument segmentation behind one interface, chosen by name: "color" (no weights: a
// colour-space classifier), "unet11", "unet16", "albunet", "linknet34" (the EndoVis 2017
// winners' networks in LibTorch, from their checkpoints: ternaus_networks.h) or "lite" (the
// project's small U-Net, lite_unet.h, trained by `endoscale train seg`). Every segmenter labels
// nothing outside the image's field stop (perception/field_stop.h), found with its options.
// Light header: no LibTorch include.

#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>

#include "endoscale/perception/field_stop.h"

namespace endoscale {

enum class SegmentationHead {
  kBinary,       // 1 logit: instrument / background
  kParts,        // 4 classes: background, shaft, wrist, claspers (docs/DESIGN.md's labels)
  kInstruments,  // 8 classes: background and 7 instrument types
};

struct Segmentation {
  cv::Mat labels;  // CV_8U at the input's size: 0/255 (binary), 0..3 (parts), 0..7 (types)
  SegmentationHead head = SegmentationHead::kBinary;  // what `labels` holds
  // The network's raw output at its input size, classes x H x W float32 (log-softmax for
  // parts / instruments, the logit for binary); empty for the colour segmenter.
  cv::Mat scores;
  // CV_8U at the input's size: 255 where the segmenter took the scene to be seen, the inside of
  // the field stop it found with SegmenterOptions.field_stop (FieldStop::inside: every pixel
  // when none was found or the option is disabled). The pose takes it instead of looking again.
  cv::Mat field_stop;
};

// The mask the pose takes (docs/DESIGN.md's labels): part labels as they are, and tool / not tool
// (0 / 255) from a binary or instrument-type segmentation, whose types are no parts.
cv::Mat PoseMask(const Segmentation& segmentation);

class Segmenter {
 public:
  virtual ~Segmenter() = default;
  // Segments a BGR image (CV_8UC3). Throws InputError for an empty or non-BGR image.
  virtual Segmentation Segment(const cv::Mat& bgr) const = 0;
  virtual std::string Describe() const = 0;
};

struct SegmenterOptions {
  std::string name = "color";  // color | unet11 | unet16 | albunet | linknet34 | lite
  // The networks' checkpoint (.pt / .pth, as their training saved it); lite: its weights
  // (default: the shipped model).
  std::string weights;
  SegmentationHead head = SegmentationHead::kParts;
  int threads = 0;  // the networks' intra-op threads, 0 = all cores
  std::string device = "cpu";
  // The network in bf16 (fast on CPUs with AVX512-BF16 or AMX). run gives it to the lite U-Net
  // when its depth network runs in bf16: the lite U-Net's IoUs are those of fp32 to the third
  // decimal (docs/results.md); for unet11 .. linknet34 it is `segment --precision bf16` only.
  bool bfloat16 = false;
  // What every segmenter takes for the lens's field stop, found on each image: nothing outside
  // it is labelled (the lite U-Net, trained on rendered views, takes a recording's uniform dark
  // bars for black shafts; the colour segmenter takes the dark frame's vignetting for tools).
  // enabled = false: the view is full-frame and every pixel is segmented. run sets it to its own
  // (RunOptions.field_stop, `--no-field-stop`).
  FieldStopOptions field_stop;
  void Check() const;  // throws InputError naming the option
};

// Throws InputError for an unknown name, missing weights (lite: and no shipped model), or
// weights that do not load.
std::unique_ptr<Segmenter> MakeSegmenter(const SegmenterOptions& options);

SegmentationHead ParseSegmentationHead(const std::string& name);  // binary | parts | instruments

// The shipped lite U-Net weights (models/lite_unet_parts.pt): looked for in $ENDOSCALE_MODELS_DIR,
// then the installed share/endoscale/models, then the source tree's models/. Empty when none
// is found. MakeSegmenter uses them for "lite" without weights.
std::string ShippedSegmenterWeights();

}  // namespace endoscale
