#include "endoscale/segmentation/segmenter.h"

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <c10/core/InferenceMode.h>

#include <cstdlib>
#include <filesystem>
#include <opencv2/imgproc.hpp>

#include "endoscale/checkpoint/device.h"
#include "endoscale/core/errors.h"
#include "endoscale/core/models.h"
#include "endoscale/core/threads.h"
#include "endoscale/perception/field_stop.h"
#include "endoscale/segmentation/color_segmenter.h"
#include "endoscale/segmentation/lite_unet.h"
#include "endoscale/segmentation/ternaus_networks.h"

namespace endoscale {

cv::Mat PoseMask(const Segmentation& segmentation) {
  if (segmentation.head == SegmentationHead::kInstruments) return segmentation.labels > 0;
  return segmentation.labels;
}

SegmentationHead ParseSegmentationHead(const std::string& name) {
  if (name == "binary") return SegmentationHead::kBinary;
  if (name == "parts") return SegmentationHead::kParts;
  if (name == "instruments") return SegmentationHead::kInstruments;
  throw OptionError("SegmenterOptions.head", "'" + name + "' is not binary, parts or instruments");
}

namespace {

bool IsTernausNetwork(const std::string& name) {
  return name == "unet11" || name == "unet16" || name == "albunet" || name == "linknet34";
}

}  // namespace

void SegmenterOptions::Check() const {
  if (name != "color" && name != "lite" && !IsTernausNetwork(name)) {
    throw OptionError("SegmenterOptions.name",
                      "'" + name +
                          "' is not a segmenter (color, lite, unet11, unet16, "
                          "albunet, linknet34)");
  }
  if (IsTernausNetwork(name) && weights.empty()) {
    throw OptionError("SegmenterOptions.weights",
                      "the " + name + " segmenter needs its checkpoint");
  }
  if (threads < 0) throw OptionError("SegmenterOptions.threads", "must be >= 0");
  CheckDevice("SegmenterOptions.device", device);
  field_stop.Check();
}

namespace {

void CheckBgr(const cv::Mat& bgr) {
  if (bgr.empty() || bgr.type() != CV_8UC3) {
    throw InputError("image", "segmentation needs a non-empty 8-bit BGR image");
  }
}

// Nothing outside the lens's view is seen, let alone an instrument: `labels` (of `bgr`'s size)
// set to 0 outside the field stop found on `bgr`, where one is found. Returns what is seen
// (Segmentation::field_stop).
cv::Mat UnlabelOutsideFieldStop(const cv::Mat& bgr, const FieldStopOptions& options,
                                cv::Mat& labels) {
  const FieldStop field_stop = DetectFieldStop(bgr, options);
  if (field_stop.found) labels.setTo(0, field_stop.inside == 0);
  return field_stop.inside;
}

class ColorSegmenter final : public Segmenter {
 public:
  explicit ColorSegmenter(const SegmenterOptions& o) { options_.field_stop = o.field_stop; }
  Segmentation Segment(const cv::Mat& bgr) const override {
    CheckBgr(bgr);
    // Its own rule for the field stop (color_segmenter.h): the dark frame and the vignetting
    // along it go, a dark region at the border of a full-frame view may stay a black shaft.
    FieldStop field_stop;
    Segmentation seg;
    seg.labels = SegmentInstrumentsByColor(bgr, options_, field_stop);
    seg.field_stop = field_stop.inside;
    return seg;
  }
  std::string Describe() const override { return "colour segmenter (no weights)"; }

 private:
  ColorSegmenterOptions options_;
};

int HeadClasses(SegmentationHead head) {
  return head == SegmentationHead::kBinary ? 1 : head == SegmentationHead::kParts ? 4 : 8;
}

const char* HeadName(SegmentationHead head) {
  return head == SegmentationHead::kBinary  ? "binary"
         : head == SegmentationHead::kParts ? "parts"
                                            : "instruments";
}

// A network of robot-surgery-segmentation (ternaus_networks.h), at the image's size rounded to
// the sides it takes, as that repository's inference runs it.
class TernausSegmenter final : public Segmenter {
 public:
  explicit TernausSegmenter(const SegmenterOptions& o)
      : network_(TernausNetwork::FromCheckpoint(
            ParseTernausArchitecture(o.name, "SegmenterOptions.name"), o.weights,
            {o.device, o.bfloat16, true})),
        options_(o) {
    const int expected = HeadClasses(o.head);
    if (network_.num_classes() != expected) {
      throw InputError(o.weights, "has " + std::to_string(network_.num_classes()) +
                                      " output classes; the " + HeadName(o.head) + " head needs " +
                                      std::to_string(expected));
    }
  }

  Segmentation Segment(const cv::Mat& bgr) const override {
    CheckBgr(bgr);
    // The network takes sides that are multiples of 32 (AlbuNet: 64): the image is resized to
    // the nearest.
    const int m = network_.input_multiple();
    const auto round = [m](int v) { return std::max(m, (v + m / 2) / m * m); };
    const cv::Size size(round(bgr.cols), round(bgr.rows));
    c10::InferenceMode guard;
    const at::Tensor out = network_.Forward(RgbTensor(bgr, size))[0];  // classes x H x W
    const int classes = static_cast<int>(out.size(0));
    Segmentation seg;
    seg.head = options_.head;
    // Scores as an H x W x classes Mat, written as (classes, H, W) by WriteNpy.
    const at::Tensor hwc = out.permute({1, 2, 0}).contiguous();
    seg.scores = cv::Mat(size, CV_32FC(classes), hwc.data_ptr<float>()).clone();
    cv::Mat labels;
    if (classes == 1) {
      labels = cv::Mat(size, CV_32F, out.data_ptr<float>()) > 0;  // 255 where the logit > 0
    } else {
      const at::Tensor arg = out.argmax(0).to(at::kByte).contiguous();
      labels = cv::Mat(size, CV_8U, arg.data_ptr<uint8_t>()).clone();
    }
    if (size != bgr.size()) cv::resize(labels, labels, bgr.size(), 0, 0, cv::INTER_NEAREST);
    seg.field_stop = UnlabelOutsideFieldStop(bgr, options_.field_stop, labels);
    seg.labels = labels;
    return seg;
  }
  std::string Describe() const override {
    return std::string(ToString(network_.architecture())) + " (" + ToString(network_.upsampling()) +
           " decoder) from " + options_.weights;
  }

 private:
  TernausNetwork network_;
  SegmenterOptions options_;
};

// The project's small U-Net (lite_unet.h), run at the size it was trained at.
class LiteUnetSegmenter final : public Segmenter {
 public:
  explicit LiteUnetSegmenter(const SegmenterOptions& o)
      : network_(LoadLiteUnet(o.weights)), options_(o) {
    if (o.head != SegmentationHead::kParts || network_->classes() != 4) {
      throw InputError(o.weights, "the lite segmenter has a 4-class parts head only (" +
                                      std::to_string(network_->classes()) + " classes here)");
    }
    // On the device; in bf16 the floating-point tensors only (Module::to would make the stored
    // input size and batch counts bf16 as well); channels-last weights and inputs: oneDNN's
    // preferred layout for its convolutions.
    std::vector<at::Tensor> tensors = network_->parameters();
    for (const at::Tensor& b : network_->buffers()) tensors.push_back(b);
    for (at::Tensor& t : tensors) {
      at::Tensor data = t.data().to(at::Device(o.device));
      if (o.bfloat16 && data.is_floating_point()) data = data.to(at::kBFloat16);
      if (data.dim() == 4) data = data.contiguous(at::MemoryFormat::ChannelsLast);
      t.set_data(data);
    }
  }

  Segmentation Segment(const cv::Mat& bgr) const override {
    CheckBgr(bgr);
    const cv::Size size = network_->input_size();
    c10::InferenceMode guard;
    at::Tensor x = NormalizeImageNet(RgbTensor(bgr, size).to(at::Device(options_.device)));
    if (options_.bfloat16) x = x.to(at::kBFloat16);
    x = x.contiguous(at::MemoryFormat::ChannelsLast);
    const at::Tensor out = at::log_softmax(network_->forward(x).to(at::kCPU, at::kFloat), 1)[0];
    Segmentation seg;
    seg.head = SegmentationHead::kParts;
    const at::Tensor hwc = out.permute({1, 2, 0}).contiguous();
    seg.scores = cv::Mat(size, CV_32FC(4), hwc.data_ptr<float>()).clone();
    const at::Tensor arg = out.argmax(0).to(at::kByte).contiguous();
    cv::Mat labels = cv::Mat(size, CV_8U, arg.data_ptr<uint8_t>()).clone();
    cv::resize(labels, seg.labels, bgr.size(), 0, 0, cv::INTER_NEAREST);
    // The network, trained on rendered views, takes a recording's uniform dark bars for black
    // shafts.
    seg.field_stop = UnlabelOutsideFieldStop(bgr, options_.field_stop, seg.labels);
    return seg;
  }
  std::string Describe() const override { return "lite U-Net from " + options_.weights; }

 private:
  mutable LiteUnet network_;  // forward() is not const in LibTorch's module API
  SegmenterOptions options_;
};

}  // namespace

std::unique_ptr<Segmenter> MakeSegmenter(const SegmenterOptions& requested) {
  requested.Check();
  KeepFreedMemoryForReuse();  // each frame's buffers would page-fault again (threads.h)
  if (requested.name == "color") return std::make_unique<ColorSegmenter>(requested);
  SegmenterOptions options = requested;
  if (options.name == "lite" && options.weights.empty()) {
    options.weights = ShippedSegmenterWeights();
    if (options.weights.empty()) {
      throw OptionError("SegmenterOptions.weights",
                        "the lite segmenter needs weights: none given and no shipped model found "
                        "(models/lite_unet_parts.pt)");
    }
  }
  if (!std::filesystem::exists(options.weights)) {
    throw InputError(options.weights, "segmenter weights not found");
  }
  at::set_num_threads(ResolveThreadCount(options.threads));
  if (options.name == "lite") return std::make_unique<LiteUnetSegmenter>(options);
  return std::make_unique<TernausSegmenter>(options);
}

std::string ShippedSegmenterWeights() { return ShippedModelPath("lite_unet_parts.pt"); }

}  // namespace endoscale
