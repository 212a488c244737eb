#pragma once

// A restricted unpickler for PyTorch checkpoints: the Python values a state dict and its
// wrapper hold (None, bool, int, float, str, bytes, tuple, list, dict / OrderedDict) and
// tensors, whose storage is fetched through a callback. No Python object is ever constructed:
// the only globals honoured are the few that torch.save writes for these values
// (collections.OrderedDict, torch._utils._rebuild_tensor_v2, torch._utils._rebuild_parameter,
// torch.<Type>Storage) and LibTorch's torch::pickle_save (torch.jit._pickle.restore_type_tag,
// an identity on its first argument); any other global is an error naming it, so a checkpoint cannot run code.

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace endoscale {

struct PickleValue;
using PickleList = std::vector<PickleValue>;
using PickleDict = std::vector<std::pair<PickleValue, PickleValue>>;  // insertion order

struct PickleValue {
  enum class Kind {
    kNone,
    kBool,
    kInt,
    kBigInt,  // an integer wider than 64 bits: its little-endian two's complement bytes
    kFloat,
    kString,
    kBytes,
    kTuple,
    kList,
    kDict,
    kTensor,
    kGlobal,   // a module.name reference (a storage type, a rebuild function)
    kStorage,  // a persistent storage reference, resolved into a tensor by its reader
    kMark,     // internal: the pickle machine's MARK
  };
  Kind kind = Kind::kNone;
  bool b = false;
  int64_t i = 0;
  double f = 0;
  std::string s;                      // string, bytes, big int bytes, or "module.name" of a global
  std::shared_ptr<PickleList> items;  // tuple, list
  std::shared_ptr<PickleDict> dict;   // dict, OrderedDict
  at::Tensor tensor;                  // tensor; for a storage, its flat 1-D data

  bool IsString() const { return kind == Kind::kString; }
  // The value of `key` in a dict with string keys, or nullptr.
  const PickleValue* Find(const std::string& key) const;
  // A short description for messages: "dict of 12", "tensor float32 [64, 3, 7, 7]", ...
  std::string Describe() const;
};

// Resolves a persistent id (the tuple torch.save writes for each storage:
// ('storage', storage_type, key, location, numel[, view_metadata])) into a 1-D tensor.
using PersistentLoader = std::function<at::Tensor(const PickleList& persistent_id)>;

// Runs the pickle program in bytes [data, data + size) (protocols 2 to 5) and returns the
// value it builds, with `consumed` set to the number of bytes read up to and including STOP.
// Throws InputError("<source>", ...) for a truncated or malformed pickle, an unsupported
// opcode, or a global outside the allowed set.
PickleValue Unpickle(const uint8_t* data, size_t size, const PersistentLoader& load_persistent,
                     const std::string& source, size_t* consumed = nullptr);

// The dtype of a torch.<Type>Storage global ("torch.FloatStorage" -> float32, ...). Throws
// InputError for a storage type this reader does not know.
at::ScalarType StorageScalarType(const std::string& storage_global, const std::string& source);

}  // namespace endoscale
