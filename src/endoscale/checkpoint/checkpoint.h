#pragma once

// Reading PyTorch checkpoints (torch.save files) in C++, without Python: the zip format
// (PyTorch >= 1.6: data.pkl and one record per storage) and the legacy format (a sequence of
// pickles followed by the raw storages), which the official Monodepth2 weights use. LibTorch
// 1.13's torch::pickle_load cannot read a state dict (an OrderedDict), hence this reader.

#include <ATen/core/Tensor.h>

#include <map>
#include <string>
#include <vector>

#include "endoscale/checkpoint/pickle.h"

namespace endoscale {

enum class CheckpointFormat { kZip, kLegacy };

struct Checkpoint {
  PickleValue root;  // what torch.save was given
  CheckpointFormat format = CheckpointFormat::kZip;
  std::string path;
};

// Loads a torch.save file. Tensors are CPU tensors that own their data. Throws InputError
// naming the file when it is missing, unreadable, truncated, of another format (a TorchScript
// archive, a pre-0.4 tar checkpoint), big-endian, or uses a global other than those a state
// dict needs.
Checkpoint LoadCheckpoint(const std::string& path);

// The tensors of a state dict, by parameter name, with the non-tensor entries alongside (the
// Monodepth2 encoder file stores its training size there: height, width, use_stereo).
struct StateDict {
  std::map<std::string, at::Tensor> tensors;
  std::map<std::string, PickleValue> extras;
  std::string source;  // the file, for messages
};

struct StateDictOptions {
  // Keys under which a wrapper dict keeps the state dict ({'model': ..., 'epoch': ...} as
  // TernausNet saves it); the first present is used, the root itself when none is.
  std::vector<std::string> wrapper_keys = {"state_dict", "model"};
  // A prefix every key carries that is removed ("module." from a DataParallel model); only
  // removed when all tensor keys carry it.
  std::string strip_prefix = "module.";
};

// Finds the state dict in a checkpoint. Throws InputError when the root (or the wrapped value)
// is not a dict with string keys, or holds no tensor.
StateDict ExtractStateDict(const Checkpoint& checkpoint, const StateDictOptions& options = {});

// The integer a state dict keeps under `key` beside its tensors (Monodepth2's encoder.pth:
// "height", "width"); 0 where it has none or that entry is not an integer.
int ExtraInt(const StateDict& state, const std::string& key);

// "[512, 256, 4, 4]": a shape as error messages give it.
std::string ShapeString(at::IntArrayRef shape);

// The tensor `name` with exactly `shape` (an empty shape accepts any), as float32. Throws
// InputError "<source>: parameter <name> is missing" or "... has shape [..], expected [..]".
at::Tensor RequireTensor(const StateDict& state, const std::string& name,
                         const std::vector<int64_t>& shape);

// Folds an eval-mode BatchNorm2d (gamma, beta, running mean and variance, eps 1e-5, torch's
// default) into the convolution before it, which then computes both:
//   conv(x) g / sqrt(v + eps) + (b - m) g / sqrt(v + eps) + beta.
// `weight` is out x in x k x k, or in x out x k x k when `transposed` (ConvTranspose2d); `bias`
// may be undefined (a bias-free convolution) and is defined on return.
void FoldBatchNorm(at::Tensor& weight, at::Tensor& bias, const at::Tensor& gamma,
                   const at::Tensor& beta, const at::Tensor& mean, const at::Tensor& var,
                   bool transposed = false);

}  // namespace endoscale
