#include "endoscale/checkpoint/checkpoint.h"

#include <ATen/ATen.h>
#include <caffe2/serialize/versions.h>
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <unordered_map>

#include "endoscale/core/errors.h"

namespace endoscale {

int ExtraInt(const StateDict& state, const std::string& key) {
  const auto it = state.extras.find(key);
  return it != state.extras.end() && it->second.kind == PickleValue::Kind::kInt
             ? static_cast<int>(it->second.i)
             : 0;
}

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

// A storage of `id` as an empty tensor, once its claimed size is known to fit in the
// `available` bytes of the file: a header claiming 10^10 elements is refused before any
// allocation.
at::Tensor AllocateStorage(const StorageId& id, size_t available, const std::string& source) {
  const size_t element = c10::elementSize(id.dtype);
  if (id.numel < 0 || static_cast<uint64_t>(id.numel) > available / element) {
    throw InputError(source, "storage " + id.key + " claims " + std::to_string(id.numel) +
                                 " elements, more than the file's " + std::to_string(available) +
                                 " bytes hold");
  }
  return at::empty({id.numel}, at::TensorOptions().dtype(id.dtype));
}

// A checkpoint file's bytes, mapped read-only rather than read into memory: its bytes are then
// neither zero-filled nor copied before its tensors' are. The shipped depth model's encoder
// (23 MB) loaded in 82-104 ms instead of 147-167 in a fresh `run` (docs/results.md, "Start and
// exit"), fresh memory's page faults being most of the cost. Read into memory where the file
// cannot be mapped (a pipe, an empty file). A file truncated by another process while mapped
// would fault; `train depth` writes a temporary file and renames it.
class FileBytes {
 public:
  explicit FileBytes(const std::string& path) {
    const int fd = open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) throw InputError(path, "cannot open the checkpoint file");
    struct stat st {};
    if (fstat(fd, &st) == 0 && S_ISREG(st.st_mode) && st.st_size > 0) {
      void* p = mmap(nullptr, static_cast<size_t>(st.st_size), PROT_READ, MAP_PRIVATE, fd, 0);
      if (p != MAP_FAILED) {
        mapped_ = static_cast<const uint8_t*>(p);
        size_ = static_cast<size_t>(st.st_size);
        madvise(p, size_, MADV_WILLNEED);  // read ahead: every byte is CRC-checked and copied
        close(fd);
        return;
      }
    }
    close(fd);
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(path, "cannot open the checkpoint file");
    copy_.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    if (in.bad()) throw InputError(path, "cannot read the checkpoint file");
    size_ = copy_.size();
  }
  ~FileBytes() {
    if (mapped_) munmap(const_cast<uint8_t*>(mapped_), size_);
  }
  FileBytes(const FileBytes&) = delete;
  FileBytes& operator=(const FileBytes&) = delete;

  const uint8_t* data() const { return mapped_ ? mapped_ : copy_.data(); }
  size_t size() const { return size_; }
  const uint8_t& operator[](size_t i) const { return data()[i]; }

 private:
  const uint8_t* mapped_ = nullptr;
  std::vector<uint8_t> copy_;
  size_t size_ = 0;
};

uint32_t Le32(const uint8_t* p) { return p[0] | p[1] << 8 | p[2] << 16 | uint32_t{p[3]} << 24; }
uint16_t Le16(const uint8_t* p) { return static_cast<uint16_t>(p[0] | p[1] << 8); }

// One entry of a torch.save archive: where its bytes lie in the file.
struct ZipRecord {
  size_t offset = 0, size = 0;
  uint32_t crc = 0;
};

// torch.save's zip archive (PyTorch >= 1.6): every entry stored (uncompressed) in one folder,
// "<archive>/data.pkl", "<archive>/data/<key>", "<archive>/version". Read here rather than with
// LibTorch's PyTorchStreamReader, whose constructor leaks its zip state when it throws on a
// corrupt file (found by fuzz/fuzz_checkpoint). Returns the records by their name inside the
// folder. Everything is checked before any allocation: the central directory and each local
// header lie within the file, names are relative with no ".." (nothing is ever extracted, but
// such a name is no torch.save archive), and entries are stored, not encrypted.
std::map<std::string, ZipRecord> ReadZipDirectory(const FileBytes& bytes, const std::string& path) {
  const size_t n = bytes.size();
  constexpr size_t kEnd = 22;  // the end-of-central-directory record, without its comment
  size_t end = std::string::npos;
  if (n >= kEnd) {
    // The record ends the file, followed by a comment of at most 65535 bytes.
    const size_t lowest = n - kEnd > 65535 ? n - kEnd - 65535 : 0;
    for (size_t i = n - kEnd + 1; i-- > lowest;) {
      if (Le32(&bytes[i]) == 0x06054b50) {
        end = i;
        break;
      }
    }
  }
  if (end == std::string::npos) throw InputError(path, "zip archive without its central directory");
  const uint32_t entries = Le16(&bytes[end + 10]);
  const uint32_t directory_size = Le32(&bytes[end + 12]), directory = Le32(&bytes[end + 16]);
  if (directory == 0xFFFFFFFF || directory_size == 0xFFFFFFFF || entries == 0xFFFF) {
    throw InputError(path, "ZIP64 archives (checkpoints over 4 GB) are not supported");
  }
  if (uint64_t{directory} + directory_size > end) {
    throw InputError(path, "zip central directory lies outside the file");
  }
  std::map<std::string, ZipRecord> records;
  std::string folder;  // "<archive>/", the first entry's
  size_t pos = directory;
  for (uint32_t e = 0; e < entries; ++e) {
    const std::string which = "zip entry " + std::to_string(e);
    if (pos + 46 > end || Le32(&bytes[pos]) != 0x02014b50)
      throw InputError(path, which + " is malformed");
    const uint16_t flags = Le16(&bytes[pos + 8]), method = Le16(&bytes[pos + 10]);
    const uint32_t crc = Le32(&bytes[pos + 16]);
    const uint32_t compressed = Le32(&bytes[pos + 20]), uncompressed = Le32(&bytes[pos + 24]);
    const size_t name_length = Le16(&bytes[pos + 28]);
    const size_t skip = name_length + Le16(&bytes[pos + 30]) + Le16(&bytes[pos + 32]);
    const uint32_t local = Le32(&bytes[pos + 42]);
    if (pos + 46 + skip > end) throw InputError(path, which + " is truncated");
    const std::string name(reinterpret_cast<const char*>(&bytes[pos + 46]), name_length);
    pos += 46 + skip;
    const bool parent = name == ".." || name.rfind("../", 0) == 0 ||
                        name.find("/../") != std::string::npos ||
                        (name.size() >= 3 && name.compare(name.size() - 3, 3, "/..") == 0);
    if (name.empty() || name[0] == '/' || name[0] == '\\' || parent ||
        name.find(':') != std::string::npos) {
      throw InputError(path, "zip entry '" + name + "' is not a relative path inside the archive");
    }
    if (e == 0) folder = name.substr(0, name.find('/') + 1);
    if (folder.size() < 2 || name.compare(0, folder.size(), folder) != 0) {
      throw InputError(path, "zip entry '" + name + "' is outside the archive's folder '" + folder +
                                 "': not a torch.save file");
    }
    if (flags & 1) throw InputError(path, "zip entry '" + name + "' is encrypted");
    if (method != 0 || compressed != uncompressed) {
      throw InputError(path, "zip entry '" + name +
                                 "' is compressed: torch.save stores its "
                                 "entries (re-save the checkpoint with torch.save)");
    }
    // The local header: its signature, the same method and name; the data after it.
    const bool local_ok = uint64_t{local} + 30 <= n && Le32(&bytes[local]) == 0x04034b50 &&
                          Le16(&bytes[local + 8]) == method &&
                          Le16(&bytes[local + 26]) == name_length &&
                          uint64_t{local} + 30 + name_length <= n &&
                          std::memcmp(&bytes[local + 30], name.data(), name_length) == 0;
    if (!local_ok) throw InputError(path, "zip entry '" + name + "' has a corrupt local header");
    const uint64_t data = uint64_t{local} + 30 + name_length + Le16(&bytes[local + 28]);
    if (data + compressed > n) {
      throw InputError(path, "zip entry '" + name + "' claims " + std::to_string(compressed) +
                                 " bytes, more than the file holds");
    }
    records[name.substr(folder.size())] = {static_cast<size_t>(data), compressed, crc};
  }
  return records;
}

// A record's bytes, checked against their CRC-32 (a corrupt or partly overwritten file).
const uint8_t* RecordBytes(const FileBytes& bytes, const ZipRecord& r, const std::string& name,
                           const std::string& path) {
  const uint8_t* p = bytes.data() + r.offset;
  const auto crc = static_cast<uint32_t>(
      crc32(0, r.size ? p : Z_NULL, static_cast<uInt>(r.size)));  // sizes < 4 GB (no ZIP64)
  if (crc != r.crc) throw InputError(path, "zip entry " + name + " is corrupt (its CRC differs)");
  return p;
}

Checkpoint LoadZip(const std::string& path, const FileBytes& bytes) {
  const std::map<std::string, ZipRecord> records = ReadZipDirectory(bytes, path);
  const auto find = [&](const std::string& name) -> const ZipRecord* {
    const auto it = records.find(name);
    return it == records.end() ? nullptr : &it->second;
  };
  if (!find("data.pkl")) {
    const bool torchscript =
        find("constants.pkl") || std::any_of(records.begin(), records.end(), [](const auto& r) {
          return r.first.rfind("code/", 0) == 0;
        });
    throw InputError(path, torchscript ? "is a TorchScript module, not a torch.save checkpoint "
                                         "(load it as a TorchScript model)"
                                       : "zip archive without data.pkl: not a torch.save file");
  }
  const ZipRecord* version = find(".data/version") ? find(".data/version") : find("version");
  if (!version)
    throw InputError(path, "zip archive without a version record: not a torch.save file");
  const uint8_t* v = RecordBytes(bytes, *version, "version", path);
  const std::string text(reinterpret_cast<const char*>(v), std::min<size_t>(version->size, 16));
  const bool digits = !text.empty() && std::all_of(text.begin(), text.end(), [](char c) {
    return (c >= '0' && c <= '9') || c == '\n';
  });
  const uint64_t number = digits ? std::strtoull(text.c_str(), nullptr, 10) : 0;
  if (number < caffe2::serialize::kMinSupportedFileFormatVersion ||
      number > caffe2::serialize::kMaxSupportedFileFormatVersion) {
    throw InputError(
        path, "torch.save format version '" + text + "' is not one this reader knows (" +
                  std::to_string(caffe2::serialize::kMinSupportedFileFormatVersion) + " to " +
                  std::to_string(caffe2::serialize::kMaxSupportedFileFormatVersion) + ")");
  }
  std::unordered_map<std::string, at::Tensor> storages;
  const PersistentLoader loader = [&](const PickleList& pid) {
    const StorageId id = ParseStorageId(pid, path);
    auto it = storages.find(id.key);
    if (it != storages.end()) return it->second;
    const std::string name = "data/" + id.key;
    const ZipRecord* record = find(name);
    if (!record) throw InputError(path, "storage record " + name + " missing");
    at::Tensor flat = AllocateStorage(id, record->size, path);
    const size_t need = static_cast<size_t>(id.numel) * flat.element_size();
    if (record->size < need) {
      throw InputError(path, "storage " + id.key + " holds " + std::to_string(record->size) +
                                 " bytes, needs " + std::to_string(need));
    }
    std::memcpy(flat.data_ptr(), RecordBytes(bytes, *record, name, path), need);
    storages.emplace(id.key, flat);
    return flat;
  };
  const ZipRecord& pkl = *find("data.pkl");
  Checkpoint c;
  c.path = path;
  c.format = CheckpointFormat::kZip;
  c.root = Unpickle(RecordBytes(bytes, pkl, "data.pkl", path), pkl.size, loader, path);
  return c;
}

// Legacy layout: pickle(magic), pickle(protocol version), pickle(sys_info), pickle(object),
// pickle(list of storage keys), then per key: int64 element count + raw little-endian data.
Checkpoint LoadLegacy(const std::string& path, const FileBytes& bytes) {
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
    at::Tensor flat = AllocateStorage(id, bytes.size() - pos, path);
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
    if (count != flat.numel()) {
      throw InputError(path, "storage " + key.s + " is truncated or of the wrong size");
    }
    const size_t nbytes = static_cast<size_t>(count) * flat.element_size();
    if (bytes.size() - pos < nbytes) {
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
    if (in && in.read(magic, 4) && std::memcmp(magic, "PK\x03\x04", 4) == 0) {
      in.close();
      return LoadZip(path, FileBytes(path));
    }
  }
  const FileBytes bytes(path);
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
