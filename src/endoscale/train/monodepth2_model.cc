#include "endoscale/train/monodepth2_model.h"

#include <ATen/ATen.h>
#include <torch/nn/init.h>
#include <torch/serialize.h>

#include <filesystem>
#include <fstream>
#include <set>

#include "endoscale/checkpoint/checkpoint.h"
#include "endoscale/core/errors.h"

namespace endoscale::train {
namespace {

namespace nn = torch::nn;
namespace fs = std::filesystem;

nn::Conv2d Conv(int in, int out, int kernel, int stride, int padding, bool bias) {
  return nn::Conv2d(nn::Conv2dOptions(in, out, kernel).stride(stride).padding(padding).bias(bias));
}

// Monodepth2's Conv3x3: reflection padding by 1, then a 3x3 convolution with bias.
struct Conv3x3Impl : nn::Module {
  Conv3x3Impl(int in, int out) { conv = register_module("conv", Conv(in, out, 3, 1, 0, true)); }
  at::Tensor forward(const at::Tensor& x) { return conv(at::reflection_pad2d(x, {1, 1, 1, 1})); }
  nn::Conv2d conv{nullptr};
};
TORCH_MODULE(Conv3x3);

// Monodepth2's ConvBlock: Conv3x3 then ELU.
struct ConvBlockImpl : nn::Module {
  ConvBlockImpl(int in, int out) { conv = register_module("conv", Conv3x3(in, out)); }
  at::Tensor forward(const at::Tensor& x) { return at::elu(conv(x)); }
  Conv3x3 conv{nullptr};
};
TORCH_MODULE(ConvBlock);

nn::Conv2d Conv(const monodepth2::ConvLayer& layer) {
  return Conv(layer.in, layer.out, layer.kernel, layer.stride, layer.padding, layer.bias);
}

// layer<k> (k = 1..4): its two blocks of the layout.
nn::Sequential MakeLayer(const std::vector<monodepth2::BasicBlockLayers>& blocks, int k) {
  return nn::Sequential(BasicBlock(blocks[2 * (k - 1)]), BasicBlock(blocks[2 * (k - 1) + 1]));
}

c10::impl::GenericDict StateDictOf(const nn::Module& module, bool half) {
  c10::impl::GenericDict dict(c10::StringType::get(), c10::AnyType::get());
  auto put = [&](const std::string& key, const at::Tensor& t) {
    at::Tensor value = t.detach().to(at::kCPU).clone();
    if (half && value.is_floating_point()) value = value.to(at::kHalf);
    dict.insert(key, value);
  };
  for (const auto& p : module.named_parameters()) put(p.key(), p.value());
  for (const auto& b : module.named_buffers()) put(b.key(), b.value());
  return dict;
}

void WriteDict(const c10::impl::GenericDict& dict, const fs::path& path) {
  const std::vector<char> bytes = torch::pickle_save(c10::IValue(dict));
  const fs::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (!out) throw InputError(path.string(), "cannot write the weights");
  }
  fs::rename(tmp, path);
}

void LoadInto(nn::Module& module, const fs::path& path) {
  const StateDict state = ExtractStateDict(LoadCheckpoint(path.string()));
  std::set<std::string> expected;
  auto assign = [&](const std::string& key, at::Tensor& target) {
    expected.insert(key);
    auto it = state.tensors.find(key);
    if (it == state.tensors.end())
      throw InputError(path.string(), "parameter " + key + " is missing");
    if (it->second.sizes() != target.sizes()) {
      throw InputError(path.string(), "parameter " + key + " has shape " +
                                          c10::str(it->second.sizes()) + ", expected " +
                                          c10::str(target.sizes()));
    }
    torch::NoGradGuard no_grad;
    target.copy_(it->second);
  };
  for (auto& p : module.named_parameters()) assign(p.key(), p.value());
  for (auto& b : module.named_buffers()) assign(b.key(), b.value());
  for (const auto& [key, tensor] : state.tensors) {
    if (!expected.count(key)) throw InputError(path.string(), "unexpected parameter " + key);
  }
}

}  // namespace

BasicBlockImpl::BasicBlockImpl(const monodepth2::BasicBlockLayers& layers) {
  conv1 = register_module("conv1", Conv(layers.conv1.conv));
  bn1 = register_module("bn1", nn::BatchNorm2d(layers.conv1.conv.out));
  conv2 = register_module("conv2", Conv(layers.conv2.conv));
  bn2 = register_module("bn2", nn::BatchNorm2d(layers.conv2.conv.out));
  if (layers.downsample) {
    downsample =
        register_module("downsample", nn::Sequential(Conv(layers.downsample->conv),
                                                     nn::BatchNorm2d(layers.downsample->conv.out)));
  }
}

at::Tensor BasicBlockImpl::forward(const at::Tensor& x) {
  at::Tensor out = at::relu(bn1(conv1(x)));
  out = bn2(conv2(out));
  return at::relu(out + (downsample ? downsample->forward(x) : x));
}

ResNet18Impl::ResNet18Impl(int input_images) {
  const monodepth2::ConvBnLayer stem = monodepth2::EncoderStem(input_images);
  conv1 = register_module("conv1", Conv(stem.conv));
  bn1 = register_module("bn1", nn::BatchNorm2d(stem.conv.out));
  const std::vector<monodepth2::BasicBlockLayers> blocks = monodepth2::EncoderBlocks();
  layer1 = register_module("layer1", MakeLayer(blocks, 1));
  layer2 = register_module("layer2", MakeLayer(blocks, 2));
  layer3 = register_module("layer3", MakeLayer(blocks, 3));
  layer4 = register_module("layer4", MakeLayer(blocks, 4));
  fc = register_module("fc", nn::Linear(monodepth2::kEncoderChannels[4], 1000));
  // torchvision's initialisation: He (fan out, ReLU) for convolutions, BN weight 1, bias 0.
  for (auto& m : modules(/*include_self=*/false)) {
    if (auto* conv = m->as<nn::Conv2d>()) {
      nn::init::kaiming_normal_(conv->weight, 0, torch::kFanOut, torch::kReLU);
    } else if (auto* bn = m->as<nn::BatchNorm2d>()) {
      nn::init::ones_(bn->weight);
      nn::init::zeros_(bn->bias);
    }
  }
}

std::vector<at::Tensor> ResNet18Impl::Features(const at::Tensor& x) {
  std::vector<at::Tensor> f;
  f.push_back(at::relu(bn1(conv1(x))));
  f.push_back(layer1->forward(at::max_pool2d(f.back(), {3, 3}, {2, 2}, {1, 1})));
  f.push_back(layer2->forward(f.back()));
  f.push_back(layer3->forward(f.back()));
  f.push_back(layer4->forward(f.back()));
  return f;
}

ResnetEncoderImpl::ResnetEncoderImpl(int input_images) {
  encoder = register_module("encoder", ResNet18(input_images));
}

std::vector<at::Tensor> ResnetEncoderImpl::forward(const at::Tensor& rgb01) {
  return encoder->Features((rgb01 - 0.45) / 0.225);
}

DepthDecoderImpl::DepthDecoderImpl() {
  decoder = register_module("decoder", nn::ModuleList());
  // Conv3x3 pads by reflection itself: the layout's padding is 0, its kernel 3.
  for (const monodepth2::ConvLayer& c : monodepth2::DecoderUpconvs()) {
    decoder->push_back(ConvBlock(c.in, c.out));
  }
  for (const monodepth2::ConvLayer& c : monodepth2::DecoderDispconvs()) {
    decoder->push_back(Conv3x3(c.in, c.out));
  }
}

std::vector<at::Tensor> DepthDecoderImpl::forward(const std::vector<at::Tensor>& features) {
  std::vector<at::Tensor> disparities(4);
  at::Tensor x = features[4];
  for (int i = 4; i >= 0; --i) {
    const int n = 2 * (4 - i);
    x = decoder[n]->as<ConvBlockImpl>()->forward(x);
    x = at::upsample_nearest2d(x, {x.size(2) * 2, x.size(3) * 2});
    if (i > 0) x = at::cat({x, features[i - 1]}, 1);
    x = decoder[n + 1]->as<ConvBlockImpl>()->forward(x);
    if (i < 4) disparities[i] = at::sigmoid(decoder[10 + i]->as<Conv3x3Impl>()->forward(x));
  }
  return disparities;
}

PoseDecoderImpl::PoseDecoderImpl() {
  net = register_module("net", nn::ModuleList());
  net->push_back(Conv(512, 256, 1, 1, 0, true));
  net->push_back(Conv(256, 256, 3, 1, 1, true));
  net->push_back(Conv(256, 256, 3, 1, 1, true));
  net->push_back(Conv(256, 12, 1, 1, 0, true));
}

PoseOutput PoseDecoderImpl::forward(const std::vector<at::Tensor>& features) {
  at::Tensor x = features[4];
  for (int i = 0; i < 4; ++i) {
    x = net[i]->as<nn::Conv2dImpl>()->forward(x);
    if (i < 3) x = at::relu(x);
  }
  const at::Tensor out = 0.01 * x.mean({2, 3}).view({-1, 2, 1, 6});
  return {out.narrow(3, 0, 3), out.narrow(3, 3, 3)};
}

Monodepth2Model::Monodepth2Model() : encoder(1), depth(), pose_encoder(2), pose() {}

std::vector<at::Tensor> Monodepth2Model::Parameters() const {
  std::vector<at::Tensor> all;
  for (const nn::Module* m :
       std::vector<const nn::Module*>{encoder.get(), depth.get(), pose_encoder.get(), pose.get()}) {
    for (const at::Tensor& p : m->parameters()) all.push_back(p);
  }
  return all;
}

void Monodepth2Model::Train(bool on) {
  encoder->train(on);
  depth->train(on);
  pose_encoder->train(on);
  pose->train(on);
}

void Monodepth2Model::To(const c10::Device& device) {
  encoder->to(device);
  depth->to(device);
  pose_encoder->to(device);
  pose->to(device);
}

void SaveMonodepth2(const Monodepth2Model& model, const std::string& directory, int width,
                    int height, bool half, bool with_pose) {
  std::error_code error;
  fs::create_directories(directory, error);
  if (error) throw InputError(directory, "cannot create the directory: " + error.message());
  c10::impl::GenericDict encoder = StateDictOf(*model.encoder, half);
  encoder.insert("height", static_cast<int64_t>(height));
  encoder.insert("width", static_cast<int64_t>(width));
  encoder.insert("use_stereo", false);
  WriteDict(encoder, fs::path(directory) / "encoder.pth");
  WriteDict(StateDictOf(*model.depth, half), fs::path(directory) / "depth.pth");
  if (!with_pose) {
    // No pose files of an earlier write may stay beside depth networks they do not belong to.
    fs::remove(fs::path(directory) / "pose_encoder.pth");
    fs::remove(fs::path(directory) / "pose.pth");
    return;
  }
  WriteDict(StateDictOf(*model.pose_encoder, half), fs::path(directory) / "pose_encoder.pth");
  WriteDict(StateDictOf(*model.pose, half), fs::path(directory) / "pose.pth");
}

void InitialisePoseEncoderFromDepthEncoder(Monodepth2Model& model) {
  torch::NoGradGuard no_grad;
  auto depth_params = model.encoder->named_parameters();
  auto depth_buffers = model.encoder->named_buffers();
  for (auto& p : model.pose_encoder->named_parameters()) {
    const at::Tensor& from = depth_params[p.key()];
    if (p.key() == "encoder.conv1.weight") {
      const int64_t images = p.value().size(1) / from.size(1);
      p.value().copy_(at::cat(std::vector<at::Tensor>(images, from), 1) / images);
    } else {
      p.value().copy_(from);
    }
  }
  for (auto& b : model.pose_encoder->named_buffers()) b.value().copy_(depth_buffers[b.key()]);
}

namespace {

void LoadDepthFiles(ResnetEncoder& encoder, DepthDecoder& depth, const fs::path& dir) {
  if (!fs::is_directory(dir)) throw InputError(dir.string(), "weights folder not found");
  LoadInto(*encoder, dir / "encoder.pth");
  LoadInto(*depth, dir / "depth.pth");
}

}  // namespace

Monodepth2DepthNetworks::Monodepth2DepthNetworks() : encoder(1), depth() {}

void LoadMonodepth2Depth(Monodepth2DepthNetworks& networks, const std::string& directory) {
  LoadDepthFiles(networks.encoder, networks.depth, directory);
}

bool LoadMonodepth2(Monodepth2Model& model, const std::string& directory, PoseFiles pose) {
  const fs::path dir(directory);
  LoadDepthFiles(model.encoder, model.depth, dir);
  const bool has_encoder = fs::exists(dir / "pose_encoder.pth"),
             has_decoder = fs::exists(dir / "pose.pth");
  if (pose == PoseFiles::kIfPresent && !has_encoder && !has_decoder) return false;
  if (has_encoder != has_decoder) {
    throw InputError((dir / (has_encoder ? "pose.pth" : "pose_encoder.pth")).string(),
                     "is missing: the pose network needs both pose_encoder.pth and pose.pth");
  }
  LoadInto(*model.pose_encoder, dir / "pose_encoder.pth");
  LoadInto(*model.pose, dir / "pose.pth");
  return true;
}

}  // namespace endoscale::train
