#include "endoscale/segmentation/lite_unet.h"

#include <torch/nn/functional/upsampling.h>
#include <torch/nn/modules/activation.h>
#include <torch/nn/modules/pooling.h>
#include <torch/serialize.h>

#include <filesystem>
#include <opencv2/imgproc.hpp>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

torch::nn::Sequential ConvBlock(int in, int out) {
  auto conv = [](int i, int o) {
    return torch::nn::Conv2d(torch::nn::Conv2dOptions(i, o, 3).padding(1).bias(false));
  };
  return torch::nn::Sequential(conv(in, out), torch::nn::BatchNorm2d(out), torch::nn::ReLU(true),
                               conv(out, out), torch::nn::BatchNorm2d(out), torch::nn::ReLU(true));
}

at::Tensor Up(const at::Tensor& x, const at::Tensor& like) {
  namespace F = torch::nn::functional;
  return F::interpolate(x, F::InterpolateFuncOptions()
                               .size(std::vector<int64_t>{like.size(2), like.size(3)})
                               .mode(torch::kBilinear)
                               .align_corners(false));
}

}  // namespace

LiteUnetImpl::LiteUnetImpl(int classes) : classes_(classes) {
  ENDOSCALE_CHECK(classes >= 1, "LiteUnet: classes must be >= 1");
  enc1 = register_module("enc1", ConvBlock(3, 16));
  enc2 = register_module("enc2", ConvBlock(16, 32));
  enc3 = register_module("enc3", ConvBlock(32, 64));
  enc4 = register_module("enc4", ConvBlock(64, 128));
  bottleneck = register_module("bottleneck", ConvBlock(128, 128));
  dec4 = register_module("dec4", ConvBlock(256, 64));
  dec3 = register_module("dec3", ConvBlock(128, 32));
  dec2 = register_module("dec2", ConvBlock(64, 16));
  dec1 = register_module("dec1", ConvBlock(32, 16));
  head = register_module("head", torch::nn::Conv2d(torch::nn::Conv2dOptions(16, classes, 1)));
  register_buffer("classes", torch::tensor({classes}, torch::kInt64));
  register_buffer("input_size", torch::tensor({320, 256}, torch::kInt64));
}

cv::Size LiteUnetImpl::input_size() const {
  const at::Tensor s = named_buffers()["input_size"];
  return {static_cast<int>(s[0].item<int64_t>()), static_cast<int>(s[1].item<int64_t>())};
}

void LiteUnetImpl::set_input_size(cv::Size size) {
  ENDOSCALE_CHECK(size.width % 16 == 0 && size.height % 16 == 0,
                  "LiteUnet: sides must be multiples of 16");
  named_buffers()["input_size"].copy_(torch::tensor({size.width, size.height}, torch::kInt64));
}

at::Tensor LiteUnetImpl::forward(const at::Tensor& x) {
  ENDOSCALE_CHECK(
      x.dim() == 4 && x.size(1) == 3 && x.size(2) % 16 == 0 && x.size(3) % 16 == 0,
      "LiteUnet: input must be (B, 3, H, W) with sides multiples of 16, got " << x.sizes());
  const auto pool = [](const at::Tensor& t) { return at::max_pool2d(t, {2, 2}); };
  const at::Tensor e1 = enc1->forward(x);
  const at::Tensor e2 = enc2->forward(pool(e1));
  const at::Tensor e3 = enc3->forward(pool(e2));
  const at::Tensor e4 = enc4->forward(pool(e3));
  const at::Tensor b = bottleneck->forward(pool(e4));
  at::Tensor d = dec4->forward(at::cat({Up(b, e4), e4}, 1));
  d = dec3->forward(at::cat({Up(d, e3), e3}, 1));
  d = dec2->forward(at::cat({Up(d, e2), e2}, 1));
  d = dec1->forward(at::cat({Up(d, e1), e1}, 1));
  return head->forward(d);
}

at::Tensor NormalizeImageNet(const at::Tensor& rgb01) {
  const at::Tensor mean = at::tensor({0.485f, 0.456f, 0.406f}, rgb01.options()).view({1, 3, 1, 1});
  const at::Tensor std = at::tensor({0.229f, 0.224f, 0.225f}, rgb01.options()).view({1, 3, 1, 1});
  return (rgb01 - mean) / std;
}

at::Tensor RgbTensor(const cv::Mat& bgr, cv::Size size) {
  cv::Mat resized = bgr;
  if (size != bgr.size()) cv::resize(bgr, resized, size, 0, 0, cv::INTER_AREA);
  cv::Mat rgb;
  cv::cvtColor(resized, rgb, cv::COLOR_BGR2RGB);
  rgb.convertTo(rgb, CV_32FC3, 1.0 / 255.0);
  // contiguous() copies out of rgb's buffer, which dies here.
  return at::from_blob(rgb.ptr<float>(), {1, size.height, size.width, 3}, at::kFloat)
      .permute({0, 3, 1, 2})
      .contiguous();
}

std::vector<torch::nn::BatchNorm2dImpl*> BatchNormLayers(torch::nn::Module& module) {
  std::vector<torch::nn::BatchNorm2dImpl*> layers;
  for (const auto& m : module.modules(/*include_self=*/false)) {
    if (auto* bn = dynamic_cast<torch::nn::BatchNorm2dImpl*>(m.get())) layers.push_back(bn);
  }
  return layers;
}

int AdaptBatchNormStatistics(LiteUnet& net, const std::function<bool(cv::Mat&)>& next_frame,
                             int batch) {
  TORCH_CHECK(batch >= 1, "AdaptBatchNormStatistics: batch must be >= 1");
  const cv::Size size = net->input_size();
  int frames = 0;
  std::vector<at::Tensor> xs;
  // The next batch's frames as network input; false when there is none left.
  auto read_batch = [&] {
    xs.clear();
    cv::Mat image;
    while (static_cast<int>(xs.size()) < batch && next_frame(image)) {
      if (image.empty() || image.type() != CV_8UC3) {
        throw InputError("frame " + std::to_string(frames), "not an 8-bit BGR image");
      }
      xs.push_back(RgbTensor(image, size));
      ++frames;
    }
    return !xs.empty();
  };
  if (!read_batch()) {
    throw InputError("frames", "no frame to re-estimate the batch norm statistics on");
  }
  const std::vector<torch::nn::BatchNorm2dImpl*> layers = BatchNormLayers(*net);
  TORCH_CHECK(!layers.empty(), "AdaptBatchNormStatistics: the network has no batch norm layer");
  std::vector<c10::optional<double>> momenta;
  for (torch::nn::BatchNorm2dImpl* bn : layers) {
    momenta.push_back(bn->options.momentum());
    bn->reset_running_stats();
    bn->options.momentum(c10::nullopt);  // cumulative average over the batches
  }
  torch::NoGradGuard no_grad;
  net->train();  // batch norm normalises with, and accumulates, each batch's statistics
  do {
    net->forward(NormalizeImageNet(at::cat(xs)));
  } while (read_batch());
  for (size_t i = 0; i < layers.size(); ++i) layers[i]->options.momentum(momenta[i]);
  net->eval();
  return frames;
}

void SaveLiteUnet(LiteUnet& net, const std::string& path, bool half) {
  torch::serialize::OutputArchive archive;
  // CPU tensors whatever device trained them: the file loads on any machine.
  for (const auto& p : net->named_parameters()) {
    const at::Tensor value = p.value().detach().to(at::kCPU);
    archive.write(p.key(), half ? value.to(at::kHalf) : value, /*is_buffer=*/true);
  }
  for (const auto& b : net->named_buffers()) {
    const at::Tensor value = b.value().to(at::kCPU);
    const bool floating = at::isFloatingType(value.scalar_type());
    archive.write(b.key(), half && floating ? value.to(at::kHalf) : value, /*is_buffer=*/true);
  }
  try {
    archive.save_to(path);
  } catch (const c10::Error& e) {
    throw InputError(path, "cannot write the segmenter weights");
  }
}

LiteUnet LoadLiteUnet(const std::string& path) {
  if (!std::filesystem::exists(path)) throw InputError(path, "segmenter weights not found");
  torch::serialize::InputArchive archive;
  try {
    archive.load_from(path);
  } catch (const c10::Error& e) {
    throw InputError(path, "not a LiteUnet weights file (LibTorch archive)");
  }
  at::Tensor classes;
  if (!archive.try_read("classes", classes, true))
    throw InputError(path, "not a LiteUnet weights file");
  LiteUnet net(static_cast<int>(classes.item<int64_t>()));
  torch::NoGradGuard no_grad;
  auto read = [&](const std::string& name, at::Tensor& target) {
    at::Tensor value;
    if (!archive.try_read(name, value, true)) throw InputError(path, "missing parameter " + name);
    if (value.sizes() != target.sizes())
      throw InputError(path, "parameter " + name + " has the wrong shape");
    target.copy_(value.to(target.scalar_type()));
  };
  for (auto& p : net->named_parameters()) read(p.key(), p.value());
  for (auto& b : net->named_buffers()) read(b.key(), b.value());
  net->eval();
  return net;
}

}  // namespace endoscale
