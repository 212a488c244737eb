#include "endoscale/checkpoint/checkpoint.h"

#include <ATen/ATen.h>
#include <caffe2/serialize/inline_container.h>

#include <cstring>
#include <fstream>
#include <unordered_map>

#include "endoscale/core/errors.h"

namespace endoscale {

std::string ShapeString(at::IntArrayRef shape) {
  std::string s = "[";
  for (size_t d = 0; d < shape.size(); ++d) s += (d ? ", " : "") + std::to_string(shape[d]);
  return s + "]";
}

namespace {

using Kind = PickleValue::Kind;

struct StorageId {
  at::ScalarType dtype;
  std::string key;
  int64_t numel;
};

// ('storage', <torch.XStorage>, key, location, numel[, view_metadata])
StorageId ParseStorageId(const PickleList& pid, const std::string& source) {
  if (pid.size() < 5 || !pid[0].IsString() || pid[0].s != "storage" ||
      pid[1].kind != Kind::kGlobal || !pid[2].IsString() || pid[4].kind != Kind::kInt) {
    throw InputError(source, "malformed storage reference in the checkpoint");
  }
  if (pid.size() > 5 && pid[5].kind != Kind::kNone) {
    throw InputError(source, "storage views (PyTorch < 0.4 checkpoints) are not supported");
  }
  return {StorageScalarType(pid[1].s, source), pid[2].s, pid[4].i};
}

std::vector<uint8_t> ReadWholeFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) throw InputError(path, "cannot open the checkpoint file");
  std::vector<uint8_t> bytes(static_cast<size_t>(in.tellg()));
  in.seekg(0);
  if (!in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()))) {
    throw InputError(path, "cannot read the checkpoint file");
  }
  return bytes;
}

Checkpoint LoadZip(const std::string& path) {
  std::unique_ptr<caffe2::serialize::PyTorchStreamReader> reader;
  try {
    reader = std::make_unique<caffe2::serialize::PyTorchStreamReader>(path);
  } catch (const c10::Error& e) {
    throw InputError(
        path, std::string("not a readable PyTorch zip archive: ") + e.what_without_backtrace());
  }
  if (!reader->hasRecord("data.pkl")) {
    const bool torchscript = reader->hasRecord("constants.pkl") || reader->hasRecord("code/");
    throw InputError(path, torchscript ? "is a TorchScript module, not a torch.save checkpoint "
                                         "(load it as a TorchScript model)"
                                       : "zip archive without data.pkl: not a torch.save file");
  }
  std::unordered_map<std::string, at::Tensor> storages;
  const PersistentLoader loader = [&](const PickleList& pid) {
    const StorageId id = ParseStorageId(pid, path);
    auto it = storages.find(id.key);
    if (it != storages.end()) return it->second;
    const std::string record = "data/" + id.key;
    if (!reader->hasRecord(record)) throw InputError(path, "storage record " + record + " missing");
    auto [data, nbytes] = reader->getRecord(record);
    at::Tensor flat = at::empty({id.numel}, at::TensorOptions().dtype(id.dtype));
    const size_t need = static_cast<size_t>(id.numel) * flat.element_size();
    if (nbytes < need) {
      throw InputError(path, "storage " + id.key + " holds " + std::to_string(nbytes) +
                                 " bytes, needs " + std::to_string(need));
    }
    std::memcpy(flat.data_ptr(), data.get(), need);
    storages.emplace(id.key, flat);
    return flat;
  };
  auto [pkl, pkl_size] = reader->getRecord("data.pkl");
  Checkpoint c;
  c.path = path;
  c.format = CheckpointFormat::kZip;
  c.root = Unpickle(static_cast<const uint8_t*>(pkl.get()), pkl_size, loader, path);
  return c;
}

// Legacy layout: pickle(magic), pickle(protocol version), pickle(sys_info), pickle(object),
// pickle(list of storage keys), then per key: int64 element count + raw little-endian data.
Checkpoint LoadLegacy(const std::string& path, const std::vector<uint8_t>& bytes) {
  size_t pos = 0, used = 0;
  const PersistentLoader no_storage = [&](const PickleList&) -> at::Tensor {
    throw InputError(path, "unexpected storage in the checkpoint header");
  };
  const auto next = [&](const PersistentLoader& loader) {
    PickleValue v = Unpickle(bytes.data() + pos, bytes.size() - pos, loader, path, &used);
    pos += used;
    return v;
  };
  // 0x1950a86a20f9469cfc6c, little-endian
  static const uint8_t kMagic[] = {0x6c, 0xfc, 0x9c, 0x46, 0xf9, 0x20, 0x6a, 0xa8, 0x50, 0x19};
  const PickleValue magic = next(no_storage);
  if (magic.kind != Kind::kBigInt || magic.s.size() != sizeof(kMagic) ||
      std::memcmp(magic.s.data(), kMagic, sizeof(kMagic)) != 0) {
    throw InputError(path, "not a PyTorch checkpoint (no zip header and no legacy magic number)");
  }
  const PickleValue version = next(no_storage);
  if (version.kind != Kind::kInt || version.i != 1001) {
    throw InputError(path, "unsupported legacy checkpoint version " + version.Describe());
  }
  const PickleValue sys_info = next(no_storage);
  if (const PickleValue* le = sys_info.Find("little_endian");
      le && le->kind == Kind::kBool && !le->b) {
    throw InputError(path, "big-endian checkpoints are not supported");
  }
  std::unordered_map<std::string, at::Tensor> storages;
  const PersistentLoader loader = [&](const PickleList& pid) {
    const StorageId id = ParseStorageId(pid, path);
    auto it = storages.find(id.key);
    if (it != storages.end()) return it->second;
    // Filled in place once the raw storages (after the pickles) are read.
    at::Tensor flat = at::empty({id.numel}, at::TensorOptions().dtype(id.dtype));
    storages.emplace(id.key, flat);
    return flat;
  };
  Checkpoint c;
  c.path = path;
  c.format = CheckpointFormat::kLegacy;
  c.root = next(loader);
  const PickleValue keys = next(no_storage);
  if (keys.kind != Kind::kList) throw InputError(path, "legacy storage key list missing");
  for (const PickleValue& key : *keys.items) {
    const auto it = storages.find(key.s);
    if (!key.IsString() || it == storages.end()) {
      throw InputError(path, "legacy storage " + key.Describe() + " is not referenced");
    }
    at::Tensor& flat = it->second;
    int64_t count = 0;
    if (bytes.size() - pos < 8) throw InputError(path, "truncated before storage " + key.s);
    std::memcpy(&count, bytes.data() + pos, 8);
    pos += 8;
    const size_t nbytes = static_cast<size_t>(count) * flat.element_size();
    if (count != flat.numel() || bytes.size() - pos < nbytes) {
      throw InputError(path, "storage " + key.s + " is truncated or of the wrong size");
    }
    std::memcpy(flat.data_ptr(), bytes.data() + pos, nbytes);
    pos += nbytes;
  }
  return c;
}

}  // namespace

Checkpoint LoadCheckpoint(const std::string& path) {
  {
    std::ifstream in(path, std::ios::binary);
    char magic[4] = {};
    if (in && in.read(magic, 4) && std::memcmp(magic, "PK\x03\x04", 4) == 0) return LoadZip(path);
  }
  const std::vector<uint8_t> bytes = ReadWholeFile(path);
  if (bytes.size() > 262 && std::memcmp(bytes.data() + 257, "ustar", 5) == 0) {
    throw InputError(path, "tar checkpoints (PyTorch < 0.4) are not supported; re-save it");
  }
  if (bytes.size() < 2 || bytes[0] != 0x80) {
    throw InputError(path, "not a PyTorch checkpoint (neither a zip archive nor a pickle)");
  }
  return LoadLegacy(path, bytes);
}

StateDict ExtractStateDict(const Checkpoint& checkpoint, const StateDictOptions& options) {
  const PickleValue* dict = &checkpoint.root;
  if (dict->kind != Kind::kDict) {
    throw InputError(checkpoint.path, "holds a " + dict->Describe() + ", not a state dict");
  }
  for (const std::string& key : options.wrapper_keys) {
    if (const PickleValue* inner = dict->Find(key); inner && inner->kind == Kind::kDict) {
      dict = inner;
      break;
    }
  }
  StateDict state;
  state.source = checkpoint.path;
  for (const auto& [k, v] : *dict->dict) {
    if (!k.IsString()) throw InputError(checkpoint.path, "state dict key " + k.Describe());
    if (v.kind == Kind::kTensor) {
      state.tensors.emplace(k.s, v.tensor);
    } else {
      state.extras.emplace(k.s, v);
    }
  }
  if (state.tensors.empty()) throw InputError(checkpoint.path, "holds no tensor");
  const std::string& prefix = options.strip_prefix;
  const bool all_prefixed =
      !prefix.empty() &&
      std::all_of(state.tensors.begin(), state.tensors.end(),
                  [&](const auto& kv) { return kv.first.compare(0, prefix.size(), prefix) == 0; });
  if (all_prefixed) {
    std::map<std::string, at::Tensor> stripped;
    for (auto& [k, v] : state.tensors) stripped.emplace(k.substr(prefix.size()), v);
    state.tensors = std::move(stripped);
  }
  return state;
}

at::Tensor RequireTensor(const StateDict& state, const std::string& name,
                         const std::vector<int64_t>& shape) {
  const auto it = state.tensors.find(name);
  if (it == state.tensors.end())
    throw InputError(state.source, "parameter " + name + " is missing");
  const at::Tensor& t = it->second;
  if (!shape.empty() && t.sizes() != at::IntArrayRef(shape)) {
    throw InputError(state.source, "parameter " + name + " has shape " + ShapeString(t.sizes()) +
                                       ", expected " + ShapeString(shape));
  }
  if (!t.is_floating_point()) {
    throw InputError(state.source, "parameter " + name + " is not floating point");
  }
  return t.to(at::kFloat).contiguous();
}

void FoldBatchNorm(at::Tensor& weight, at::Tensor& bias, const at::Tensor& gamma,
                   const at::Tensor& beta, const at::Tensor& mean, const at::Tensor& var,
                   bool transposed) {
  constexpr double kBatchNormEps = 1e-5;  // torch.nn.BatchNorm2d's default
  const at::Tensor scale = gamma / at::sqrt(var + kBatchNormEps);
  weight = weight * (transposed ? scale.view({1, -1, 1, 1}) : scale.view({-1, 1, 1, 1}));
  const at::Tensor b = bias.defined() ? bias : at::zeros_like(scale);
  bias = beta + (b - mean) * scale;
}

}  // namespace endoscale
