#pragma once

// Monodepth2's trainable networks (Godard et al. 2019) as LibTorch modules whose parameter
// names are the official repository's, so that their state dicts are Monodepth2's files:
//   encoder.pth / pose_encoder.pth  "encoder.conv1.weight", "encoder.layer1.0.bn1.running_mean",
//                                   ... (torchvision's resnet18 under "encoder.", fc included)
//   depth.pth                       "decoder.<n>.conv.conv.weight" (n = 0..9, up-convolutions
//                                   for i = 4..0, j = 0, 1), "decoder.<10 + s>.conv.weight"
//   pose.pth                        "net.0" squeeze 1x1 512->256, "net.1", "net.2" 3x3 256->256,
//                                   "net.3" 1x1 256->12 (axis-angle and translation of 2 frames)
// The depth networks' layers (channels, kernels, strides, names) are those of
// depth/monodepth2_layout.h, the architecture's one definition, which the inference path
// (depth/monodepth2_network.h) reads the first two files by. LibTorch header: include only
// where the networks are trained.

#include <c10/core/Device.h>
#include <torch/nn/module.h>
#include <torch/nn/modules/batchnorm.h>
#include <torch/nn/modules/container/modulelist.h>
#include <torch/nn/modules/container/sequential.h>
#include <torch/nn/modules/conv.h>
#include <torch/nn/modules/linear.h>

#include <string>
#include <vector>

#include "endoscale/depth/monodepth2_layout.h"

namespace endoscale::train {

// ResNet18's BasicBlock: conv3x3-BN-ReLU-conv3x3-BN plus the (projected) identity, ReLU; its
// layers as depth/monodepth2_layout.h defines them.
struct BasicBlockImpl : torch::nn::Module {
  explicit BasicBlockImpl(const monodepth2::BasicBlockLayers& layers);
  at::Tensor forward(const at::Tensor& x);

  torch::nn::Conv2d conv1{nullptr}, conv2{nullptr};
  torch::nn::BatchNorm2d bn1{nullptr}, bn2{nullptr};
  torch::nn::Sequential downsample{nullptr};  // conv1x1/stride + BN where the shape changes
};
TORCH_MODULE(BasicBlock);

// torchvision's resnet18 with `input_images` stacked RGB images as input (3 * input_images
// channels), He-initialised as torchvision does (no pretrained weights: none can be
// downloaded here). `fc` is kept, unused, so that the state dict is the official one.
struct ResNet18Impl : torch::nn::Module {
  explicit ResNet18Impl(int input_images);
  // The five feature maps Monodepth2's decoders use: relu(bn1(conv1)) at 1/2, layer1..4 at
  // 1/4..1/32 (64, 64, 128, 256, 512 channels).
  std::vector<at::Tensor> Features(const at::Tensor& x);

  torch::nn::Conv2d conv1{nullptr};
  torch::nn::BatchNorm2d bn1{nullptr};
  torch::nn::Sequential layer1{nullptr}, layer2{nullptr}, layer3{nullptr}, layer4{nullptr};
  torch::nn::Linear fc{nullptr};
};
TORCH_MODULE(ResNet18);

// Monodepth2's ResnetEncoder: x' = (x - 0.45) / 0.225 on RGB in [0, 1], then ResNet18.
struct ResnetEncoderImpl : torch::nn::Module {
  explicit ResnetEncoderImpl(int input_images);
  std::vector<at::Tensor> forward(const at::Tensor& rgb01);

  ResNet18 encoder{nullptr};
};
TORCH_MODULE(ResnetEncoder);

// Monodepth2's DepthDecoder (see depth/monodepth2_network.h for the equations). Returns the
// sigmoid disparities at scales 0..3 (scale s at 1 / 2^s of the input).
struct DepthDecoderImpl : torch::nn::Module {
  DepthDecoderImpl();
  std::vector<at::Tensor> forward(const std::vector<at::Tensor>& features);

  torch::nn::ModuleList decoder{nullptr};
};
TORCH_MODULE(DepthDecoder);

// Monodepth2's PoseDecoder for one input feature set and two predicted frames:
//   x = relu(net.0(f4)); x = relu(net.1(x)); x = relu(net.2(x)); x = net.3(x);
//   out = 0.01 * mean_{h,w}(x) viewed as (B, 2, 1, 6) -> axis-angle out[..., :3],
//   translation out[..., 3:]. Only frame 0 of the two is used, as Monodepth2 does.
struct PoseOutput {
  at::Tensor axis_angle;   // (B, 2, 1, 3)
  at::Tensor translation;  // (B, 2, 1, 3)
};
struct PoseDecoderImpl : torch::nn::Module {
  PoseDecoderImpl();
  PoseOutput forward(const std::vector<at::Tensor>& features);

  torch::nn::ModuleList net{nullptr};
};
TORCH_MODULE(PoseDecoder);

// The four networks of a Monodepth2 training.
struct Monodepth2Model {
  Monodepth2Model();
  ResnetEncoder encoder{nullptr};  // one image
  DepthDecoder depth{nullptr};
  ResnetEncoder pose_encoder{nullptr};  // two stacked images
  PoseDecoder pose{nullptr};

  std::vector<at::Tensor> Parameters() const;
  void Train(bool on);
  // Every parameter and buffer of the four networks to `device` (DepthTrainingOptions.device).
  // The tensors stay the same objects (their data moves), so Parameters() taken before still
  // name them; loading (LoadMonodepth2) copies into them wherever they are.
  void To(const c10::Device& device);
};

// The depth half of a Monodepth2 model, the networks inference runs, without the pose networks:
// for a frozen copy that needs no motion (the anchor term's, DepthTrainingOptions.anchor_weight).
struct Monodepth2DepthNetworks {
  Monodepth2DepthNetworks();
  ResnetEncoder encoder{nullptr};  // one image
  DepthDecoder depth{nullptr};
};

// Writes the four state dicts as Monodepth2 does (torch.save's zip format, plain dicts, which
// PyTorch's torch.load and load_state_dict accept and this project's checkpoint reader reads):
// directory/encoder.pth (with "height", "width" and "use_stereo" = False), depth.pth,
// pose_encoder.pth, pose.pth. Floating-point tensors are stored as float16 when `half`.
// Without `with_pose`, the depth networks' two files only (a depth-only model, as shipped).
// Throws InputError naming the file if it cannot be written.
void SaveMonodepth2(const Monodepth2Model& model, const std::string& directory, int width,
                    int height, bool half, bool with_pose = true);

// Initialises the pose encoder from the depth encoder as Monodepth2 initialises its pose
// encoder from a pretrained single-image ResNet (resnet_multiimage_input): every parameter and
// buffer copied, but conv1.weight, which is the depth encoder's repeated for each of the two
// stacked images and divided by two. So the pose encoder sees the pair (x, x) as the depth
// encoder sees x. Used when fine-tuning from a depth-only model: a pose encoder with features
// of endoscopic images learns the motion in far fewer steps than one from random weights.
void InitialisePoseEncoderFromDepthEncoder(Monodepth2Model& model);

// Whether the pose network's files must be there (a training's own output) or may be missing
// (a depth-only model such as models/monodepth2_synth: the pose network keeps its weights).
enum class PoseFiles { kRequired, kIfPresent };

// Loads parameters and buffers from files written by SaveMonodepth2 (or by Monodepth2),
// strictly: a missing, unexpected or misshapen entry is an InputError naming the file and key;
// so is one of the two pose files without the other. Returns whether the pose network was
// loaded.
bool LoadMonodepth2(Monodepth2Model& model, const std::string& directory,
                    PoseFiles pose = PoseFiles::kRequired);
// The same for the depth networks alone: encoder.pth and depth.pth, strictly; pose files, if
// any, are not read.
void LoadMonodepth2Depth(Monodepth2DepthNetworks& networks, const std::string& directory);

}  // namespace endoscale::train
