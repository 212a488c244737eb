#include "endoscale/depth/monodepth2_int8.h"

#include <ATen/ATen.h>
#include <ATen/core/dispatch/Dispatcher.h>
#include <ATen/native/quantized/PackedParams.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

using Packed = c10::intrusive_ptr<ConvPackedParamsBase<2>>;

struct Quantization {
  double scale = 1;
  int64_t zero_point = 0;
};

// Affine uint8 parameters covering [lo, hi] and 0 (PyTorch's MinMax observer). fbgemm's AVX2
// kernels want 7-bit activations (PyTorch's reduce_range), or their 16-bit sums can saturate.
Quantization AffineFor(std::pair<float, float> range, bool reduce_range) {
  const double lo = std::min(0.0f, range.first), hi = std::max(0.0f, range.second);
  const int qmax = reduce_range ? 127 : 255;
  Quantization q;
  q.scale = hi > lo ? (hi - lo) / qmax : 1.0;
  q.zero_point = std::clamp<int64_t>(std::llround(-lo / q.scale), 0, qmax);
  return q;
}

at::QEngine ChooseEngine() {
  const auto& engines = at::globalContext().supportedQEngines();
  for (const at::QEngine e : {at::QEngine::FBGEMM, at::QEngine::ONEDNN}) {
    if (std::find(engines.begin(), engines.end(), e) != engines.end()) return e;
  }
  throw InputError("precision int8", "this LibTorch has no x86 quantized engine (fbgemm, onednn)");
}

const auto& PrepackOp() {
  static const auto op =
      c10::Dispatcher::singleton()
          .findSchemaOrThrow("quantized::conv2d_prepack", "")
          .typed<Packed(at::Tensor, c10::optional<at::Tensor>, c10::List<int64_t>,
                        c10::List<int64_t>, c10::List<int64_t>, int64_t)>();
  return op;
}

const auto& ConvOp(bool relu) {
  using Signature = at::Tensor(at::Tensor, const Packed&, double, int64_t);
  static const auto plain =
      c10::Dispatcher::singleton().findSchemaOrThrow("quantized::conv2d", "new").typed<Signature>();
  static const auto fused = c10::Dispatcher::singleton()
                                .findSchemaOrThrow("quantized::conv2d_relu", "new")
                                .typed<Signature>();
  return relu ? fused : plain;
}

const auto& AddReluOp() {
  static const auto op = c10::Dispatcher::singleton()
                             .findSchemaOrThrow("quantized::add_relu", "")
                             .typed<at::Tensor(at::Tensor, at::Tensor, double, int64_t)>();
  return op;
}

const std::pair<float, float>& RangeOf(const ActivationRanges& ranges, const std::string& name) {
  const auto it = ranges.find(name);
  if (it == ranges.end()) {
    throw InputError(kInt8RangesFile, "has no range for the activation '" + name +
                                          "' (calibrate again: endoscale depth --calibrate-int8)");
  }
  return it->second;
}

}  // namespace

struct Int8Encoder::Impl {
  struct QConv {
    at::Tensor weight;  // per-channel qint8
    c10::optional<at::Tensor> bias;
    int64_t stride = 1, padding = 0;
    Quantization out;
    bool relu = false;
    // Packed weights per input height and width. LibTorch 1.13's oneDNN engine packs them in
    // the blocked format it chose for the first input's shape, and another shape's primitive
    // then cannot use them ("could not create a primitive descriptor for a reorder primitive",
    // 320x256 followed by 640x512); packing is cheap and done once per size.
    mutable std::map<std::pair<int64_t, int64_t>, Packed> packed;
  };
  struct QBlock {
    QConv conv1, conv2, downsample;
    bool has_downsample = false;
    Quantization out;
  };
  bool reduce_range = false;
  Quantization input;
  QConv stem;
  std::vector<QBlock> blocks;
  mutable std::mutex packing;

  QConv Quantize(const Monodepth2Network::ConvBn& layer, const std::pair<float, float>& range,
                 bool relu) const {
    ENDOSCALE_CHECK(layer.folded, "the int8 encoder needs its batch norms folded");
    const Monodepth2Network::Conv& c = layer.conv;
    const at::Tensor w = c.weight.to(at::kFloat).contiguous();
    const at::Tensor scales = (w.abs().amax({1, 2, 3}) / 127.0).clamp_min(1e-12).to(at::kDouble);
    QConv q;
    q.weight =
        at::quantize_per_channel(w, scales, at::zeros({w.size(0)}, at::kLong), 0, at::kQInt8);
    if (c.bias.defined()) q.bias = c.bias.to(at::kFloat).contiguous();
    q.stride = c.stride;
    q.padding = c.padding;
    q.out = AffineFor(range, reduce_range);
    q.relu = relu;
    return q;
  }

  const Packed& PackedFor(const QConv& c, const at::Tensor& qx) const {
    const std::lock_guard<std::mutex> lock(packing);
    const std::pair<int64_t, int64_t> size(qx.size(2), qx.size(3));
    auto it = c.packed.find(size);
    if (it == c.packed.end()) {
      it = c.packed
               .emplace(size,
                        PrepackOp().call(c.weight, c.bias, c10::List<int64_t>({c.stride, c.stride}),
                                         c10::List<int64_t>({c.padding, c.padding}),
                                         c10::List<int64_t>({1, 1}), 1))
               .first;
    }
    return it->second;
  }

  at::Tensor Run(const QConv& c, const at::Tensor& qx) const {
    return ConvOp(c.relu).call(qx, PackedFor(c, qx), c.out.scale, c.out.zero_point);
  }
};

Int8Encoder::Int8Encoder(const Monodepth2Network::ConvBn& stem,
                         const std::vector<Monodepth2Network::BasicBlock>& blocks,
                         const ActivationRanges& ranges)
    : impl_(std::make_unique<Impl>()) {
  const at::QEngine engine = ChooseEngine();
  // The engine is process-wide state of LibTorch; every quantized op of this process runs on it.
  at::globalContext().setQEngine(engine);
  impl_->reduce_range = engine == at::QEngine::FBGEMM;
  impl_->input = AffineFor(RangeOf(ranges, "input"), impl_->reduce_range);
  impl_->stem = impl_->Quantize(stem, RangeOf(ranges, "conv1"), /*relu=*/true);
  for (const Monodepth2Network::BasicBlock& b : blocks) {
    Impl::QBlock q;
    q.conv1 = impl_->Quantize(b.conv1, RangeOf(ranges, b.name + ".conv1"), /*relu=*/true);
    q.conv2 = impl_->Quantize(b.conv2, RangeOf(ranges, b.name + ".conv2"), /*relu=*/false);
    q.has_downsample = b.has_downsample;
    if (b.has_downsample) {
      q.downsample =
          impl_->Quantize(b.downsample, RangeOf(ranges, b.name + ".downsample"), /*relu=*/false);
    }
    q.out = AffineFor(RangeOf(ranges, b.name + ".out"), impl_->reduce_range);
    impl_->blocks.push_back(std::move(q));
  }
}

Int8Encoder::~Int8Encoder() = default;

std::vector<at::Tensor> Int8Encoder::Encode(const at::Tensor& x) const {
  const Impl& m = *impl_;
  at::Tensor q =
      at::quantize_per_tensor(x.to(at::kFloat).contiguous(at::MemoryFormat::ChannelsLast),
                              m.input.scale, m.input.zero_point, at::kQUInt8);
  std::vector<at::Tensor> features;
  q = m.Run(m.stem, q);
  features.push_back(q.dequantize());
  const std::vector<int64_t> kernel{3, 3}, stride{2, 2}, padding{1, 1}, dilation{1, 1};
  q = at::max_pool2d(q, kernel, stride, padding, dilation);  // max commutes with quantization
  for (size_t b = 0; b < m.blocks.size(); ++b) {
    const Impl::QBlock& block = m.blocks[b];
    const at::Tensor y = m.Run(block.conv2, m.Run(block.conv1, q));
    const at::Tensor identity = block.has_downsample ? m.Run(block.downsample, q) : q;
    q = AddReluOp().call(y, identity, block.out.scale, block.out.zero_point);
    if (b % 2 == 1) features.push_back(q.dequantize());
  }
  return features;
}

}  // namespace endoscale
