#include "endoscale/depth/monodepth2_network.h"

#include <ATen/ATen.h>

#include "endoscale/core/errors.h"
#include "endoscale/depth/monodepth2_int8.h"
#include "endoscale/depth/monodepth2_layout.h"
#include "endoscale/io/files.h"

namespace endoscale {
namespace {

constexpr double kBatchNormEps = 1e-5;  // torchvision's BatchNorm2d default

Monodepth2Network::Conv LoadConv(const StateDict& s, const monodepth2::ConvLayer& layer) {
  Monodepth2Network::Conv c;
  c.weight =
      RequireTensor(s, layer.name + ".weight", {layer.out, layer.in, layer.kernel, layer.kernel});
  if (layer.bias) c.bias = RequireTensor(s, layer.name + ".bias", {layer.out});
  c.stride = layer.stride;
  c.padding = layer.padding;
  return c;
}

Monodepth2Network::BatchNorm LoadBn(const StateDict& s, const std::string& name, int ch) {
  return {RequireTensor(s, name + ".weight", {ch}), RequireTensor(s, name + ".bias", {ch}),
          RequireTensor(s, name + ".running_mean", {ch}),
          RequireTensor(s, name + ".running_var", {ch})};
}

// The layer with its batch norm folded into the convolution (checkpoint.h).
Monodepth2Network::ConvBn Fold(Monodepth2Network::ConvBn layer) {
  FoldBatchNorm(layer.conv.weight, layer.conv.bias, layer.bn.weight, layer.bn.bias, layer.bn.mean,
                layer.bn.var);
  layer.folded = true;
  return layer;
}

Monodepth2Network::ConvBn LoadConvBn(const StateDict& s, const monodepth2::ConvBnLayer& spec,
                                     bool fold) {
  Monodepth2Network::ConvBn layer{LoadConv(s, spec.conv), LoadBn(s, spec.bn, spec.conv.out), false};
  return fold ? Fold(std::move(layer)) : layer;
}

// One pixel of reflection padding, by concatenating the mirrored rows and columns: exact, and
// in LibTorch 1.13 2-3 times faster than reflection_pad2d on NCHW tensors (much more on
// channels-last ones), which also has no CPU kernel for bf16.
at::Tensor ReflectionPad1(const at::Tensor& x) {
  const int64_t h = x.size(2), w = x.size(3);
  const at::Tensor rows = at::cat({x.narrow(2, 1, 1), x, x.narrow(2, h - 2, 1)}, 2);
  return at::cat({rows.narrow(3, 1, 1), rows, rows.narrow(3, w - 2, 1)}, 3);
}

// "encoder.layer1.0.conv1" -> "layer1.0".
std::string BlockName(const monodepth2::BasicBlockLayers& spec) {
  const std::string& conv1 = spec.conv1.conv.name;
  const std::string prefix = "encoder.", suffix = ".conv1";
  return conv1.substr(prefix.size(), conv1.size() - prefix.size() - suffix.size());
}

void Record(ActivationRanges* ranges, const std::string& name, const at::Tensor& t) {
  if (!ranges) return;
  const auto [lo, hi] = at::aminmax(t.to(at::kFloat));
  WidenRange(*ranges, name, lo.item<float>(), hi.item<float>());
}

void CheckInt8Options(const RelativeDepthOptions& options, const ActivationRanges* ranges) {
  if (options.precision != InferencePrecision::kInt8) return;
  if (!ranges) {
    throw OptionError("RelativeDepthOptions.precision",
                      "int8 needs the encoder's activation ranges (int8_ranges.json)");
  }
  if (!options.fold_batchnorm) {
    throw InputError("RelativeDepthOptions",
                     "fold_batchnorm is false: int8 needs batch norms folded");
  }
  if (at::Device(options.device).type() != at::kCPU) {
    throw OptionError("RelativeDepthOptions.precision",
                      "int8 runs on the CPU only, not on '" + options.device + "'");
  }
}

}  // namespace

Monodepth2Network::Monodepth2Network(const StateDict& encoder, const StateDict& decoder,
                                     const RelativeDepthOptions& options,
                                     const ActivationRanges* int8_ranges)
    : options_(options) {
  options_.Check();
  CheckInt8Options(options_, int8_ranges);
  const bool fold = options.fold_batchnorm;
  conv1_ = LoadConvBn(encoder, monodepth2::EncoderStem(1), fold);
  for (const monodepth2::BasicBlockLayers& spec : monodepth2::EncoderBlocks()) {
    BasicBlock block;
    block.name = BlockName(spec);
    block.conv1 = LoadConvBn(encoder, spec.conv1, fold);
    block.conv2 = LoadConvBn(encoder, spec.conv2, fold);
    if (spec.downsample) {
      block.has_downsample = true;
      block.downsample = LoadConvBn(encoder, *spec.downsample, fold);
    }
    blocks_.push_back(std::move(block));
  }
  for (const monodepth2::ConvLayer& spec : monodepth2::DecoderUpconvs()) {
    upconvs_.push_back(LoadConv(decoder, spec));
  }
  for (const monodepth2::ConvLayer& spec : monodepth2::DecoderDispconvs()) {
    dispconvs_.push_back(LoadConv(decoder, spec));
  }
  trained_width_ = ExtraInt(encoder, "width");
  trained_height_ = ExtraInt(encoder, "height");

  // Move every weight once to the device, layout and precision inference uses.
  const auto prep = [&](at::Tensor& t) {
    if (t.defined()) t = Prepare(t);
  };
  const auto prep_conv = [&](Conv& c) {
    prep(c.weight);
    prep(c.bias);
  };
  const auto prep_layer = [&](ConvBn& l) {
    prep_conv(l.conv);
    prep(l.bn.weight);
    prep(l.bn.bias);
    prep(l.bn.mean);
    prep(l.bn.var);
  };
  prep_layer(conv1_);
  for (auto& b : blocks_) {
    prep_layer(b.conv1);
    prep_layer(b.conv2);
    if (b.has_downsample) prep_layer(b.downsample);
  }
  for (auto& c : upconvs_) prep_conv(c);
  for (auto& c : dispconvs_) prep_conv(c);
  if (int8_ranges) int8_encoder_ = std::make_unique<Int8Encoder>(conv1_, blocks_, *int8_ranges);
}

Monodepth2Network::Monodepth2Network(Monodepth2Network&&) noexcept = default;
Monodepth2Network::~Monodepth2Network() = default;

Monodepth2Network Monodepth2Network::FromDirectory(const std::string& directory,
                                                   const RelativeDepthOptions& options) {
  const StateDictOptions no_wrapper{{}, ""};
  const std::string encoder_path = directory + "/encoder.pth";
  const StateDict encoder = ExtractStateDict(LoadCheckpoint(encoder_path), no_wrapper);
  const StateDict decoder = ExtractStateDict(LoadCheckpoint(directory + "/depth.pth"), no_wrapper);
  if (options.precision != InferencePrecision::kInt8) {
    return Monodepth2Network(encoder, decoder, options);
  }
  const std::string ranges_path = directory + "/" + kInt8RangesFile;
  const Int8Calibration calibration = ReadInt8Calibration(ranges_path);
  if (calibration.encoder_digest != FileDigest(encoder_path)) {
    throw InputError(ranges_path, "was made for another encoder.pth (digest " +
                                      calibration.encoder_digest +
                                      "); calibrate again: endoscale depth --calibrate-int8");
  }
  const std::string normalization = ToString(options.normalization);
  if (calibration.normalization != normalization) {
    throw InputError(ranges_path, "was recorded with input normalisation '" +
                                      calibration.normalization + "', this run uses '" +
                                      normalization + "' (--normalize)");
  }
  return Monodepth2Network(encoder, decoder, options, &calibration.ranges);
}

void Monodepth2Network::RecordEncoderRanges(const at::Tensor& rgb, ActivationRanges& ranges) const {
  at::Tensor x = Prepare(rgb);
  if (options_.normalization == InputNormalization::kMonodepth2) x = (x - 0.45) / 0.225;
  Record(&ranges, "input", x);
  Encode(x, &ranges);
}

at::Tensor Monodepth2Network::Prepare(const at::Tensor& t) const {
  at::Tensor out = t.to(at::Device(options_.device));
  if (options_.precision == InferencePrecision::kBFloat16) out = out.to(at::kBFloat16);
  if (options_.channels_last && out.dim() == 4) {
    out = out.contiguous(at::MemoryFormat::ChannelsLast);
  }
  return out;
}

at::Tensor Monodepth2Network::RunConvBn(const ConvBn& layer, const at::Tensor& x) const {
  const Conv& c = layer.conv;
  at::Tensor y = at::conv2d(x, c.weight, c.bias, c.stride, c.padding);
  if (!layer.folded) {
    y = at::batch_norm(y, layer.bn.weight, layer.bn.bias, layer.bn.mean, layer.bn.var,
                       /*training=*/false, 0.1, kBatchNormEps, /*cudnn_enabled=*/true);
  }
  return y;
}

at::Tensor Monodepth2Network::RunBlock(const BasicBlock& block, const at::Tensor& x,
                                       ActivationRanges* record) const {
  at::Tensor y = at::relu(RunConvBn(block.conv1, x));
  Record(record, block.name + ".conv1", y);
  y = RunConvBn(block.conv2, y);
  Record(record, block.name + ".conv2", y);
  const at::Tensor identity = block.has_downsample ? RunConvBn(block.downsample, x) : x;
  if (block.has_downsample) Record(record, block.name + ".downsample", identity);
  at::Tensor out = at::relu(y + identity);
  Record(record, block.name + ".out", out);
  return out;
}

std::vector<at::Tensor> Monodepth2Network::Encode(const at::Tensor& x,
                                                  ActivationRanges* record) const {
  if (int8_encoder_ && !record) {
    // The decoder's own layout (its concatenations and convolutions would reorder otherwise).
    std::vector<at::Tensor> features = int8_encoder_->Encode(x);
    for (at::Tensor& f : features) {
      f = f.contiguous(options_.channels_last ? at::MemoryFormat::ChannelsLast
                                              : at::MemoryFormat::Contiguous);
    }
    return features;
  }
  std::vector<at::Tensor> features;
  features.push_back(at::relu(RunConvBn(conv1_, x)));
  Record(record, "conv1", features.back());
  at::Tensor y = at::max_pool2d(features.back(), 3, 2, 1);
  for (size_t b = 0; b < blocks_.size(); ++b) {
    y = RunBlock(blocks_[b], y, record);
    if (b % 2 == 1) features.push_back(y);
  }
  return features;
}

std::vector<at::Tensor> Monodepth2Network::Forward(const at::Tensor& rgb, int num_scales) const {
  if (rgb.dim() != 4 || rgb.size(1) != 3) {
    throw InputError("Monodepth2 input",
                     "expected N x 3 x H x W, got " + std::to_string(rgb.dim()) + " dimensions");
  }
  if (rgb.size(2) % 32 || rgb.size(3) % 32 || rgb.size(2) == 0 || rgb.size(3) == 0) {
    throw InputError("Monodepth2 input", "height and width must be positive multiples of 32, got " +
                                             std::to_string(rgb.size(3)) + "x" +
                                             std::to_string(rgb.size(2)));
  }
  if (num_scales < 1 || num_scales > 4) throw InputError("num_scales", "must be in 1..4");
  at::Tensor x = Prepare(rgb);
  if (options_.normalization == InputNormalization::kMonodepth2) x = (x - 0.45) / 0.225;

  const std::vector<at::Tensor> features = Encode(x);

  const auto conv3x3 = [](const Conv& c, const at::Tensor& in) {
    return at::conv2d(ReflectionPad1(in), c.weight, c.bias);
  };
  std::vector<at::Tensor> disparities(num_scales);
  x = features[4];
  for (int i = 4, n = 0; i >= 0; --i) {
    x = conv3x3(upconvs_[n++], x);
    at::elu_(x);
    x = at::upsample_nearest2d(x, {2 * x.size(2), 2 * x.size(3)});
    if (i > 0) x = at::cat({x, features[i - 1]}, 1);
    x = conv3x3(upconvs_[n++], x);
    at::elu_(x);
    if (i < num_scales) {
      disparities[i] = at::sigmoid(conv3x3(dispconvs_[i], x)).to(at::kCPU, at::kFloat).contiguous();
    }
  }
  return disparities;
}

}  // namespace endoscale
