#include "endoscale/checkpoint/pickle.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cstring>
#include <memory>
#include <string>
#include <unordered_map>

#include "endoscale/core/errors.h"

namespace endoscale {

const PickleValue* PickleValue::Find(const std::string& key) const {
  if (kind != Kind::kDict) return nullptr;
  for (const auto& [k, v] : *dict) {
    if (k.IsString() && k.s == key) return &v;
  }
  return nullptr;
}

std::string PickleValue::Describe() const {
  switch (kind) {
    case Kind::kNone:
      return "None";
    case Kind::kBool:
      return b ? "True" : "False";
    case Kind::kInt:
      return "int " + std::to_string(i);
    case Kind::kBigInt:
      return "int (" + std::to_string(s.size()) + " bytes)";
    case Kind::kFloat:
      return "float " + std::to_string(f);
    case Kind::kString:
      return "str '" + s + "'";
    case Kind::kBytes:
      return "bytes (" + std::to_string(s.size()) + ")";
    case Kind::kTuple:
      return "tuple of " + std::to_string(items->size());
    case Kind::kList:
      return "list of " + std::to_string(items->size());
    case Kind::kDict:
      return "dict of " + std::to_string(dict->size());
    case Kind::kTensor: {
      std::string shape;
      for (int64_t d : tensor.sizes()) shape += (shape.empty() ? "" : ", ") + std::to_string(d);
      return std::string("tensor ") + c10::toString(tensor.scalar_type()) + " [" + shape + "]";
    }
    case Kind::kGlobal:
      return "global " + s;
    case Kind::kStorage:
      return "storage";
    case Kind::kMark:
      return "mark";
  }
  return "?";
}

at::ScalarType StorageScalarType(const std::string& storage_global, const std::string& source) {
  static const std::unordered_map<std::string, at::ScalarType> kTypes = {
      {"torch.FloatStorage", at::kFloat}, {"torch.DoubleStorage", at::kDouble},
      {"torch.HalfStorage", at::kHalf},   {"torch.BFloat16Storage", at::kBFloat16},
      {"torch.LongStorage", at::kLong},   {"torch.IntStorage", at::kInt},
      {"torch.ShortStorage", at::kShort}, {"torch.CharStorage", at::kChar},
      {"torch.ByteStorage", at::kByte},   {"torch.BoolStorage", at::kBool},
  };
  const auto it = kTypes.find(storage_global);
  if (it == kTypes.end()) {
    throw InputError(source, "unsupported storage type " + storage_global);
  }
  return it->second;
}

namespace {

using Kind = PickleValue::Kind;

PickleValue MakeInt(int64_t v) {
  PickleValue p;
  p.kind = Kind::kInt;
  p.i = v;
  return p;
}
PickleValue MakeString(std::string s, Kind kind = Kind::kString) {
  PickleValue p;
  p.kind = kind;
  p.s = std::move(s);
  return p;
}
PickleValue MakeSequence(Kind kind, PickleList items) {
  PickleValue p;
  p.kind = kind;
  p.items = std::make_shared<PickleList>(std::move(items));
  return p;
}
PickleValue MakeDict() {
  PickleValue p;
  p.kind = Kind::kDict;
  p.dict = std::make_shared<PickleDict>();
  return p;
}
PickleValue MakeTensor(at::Tensor t) {
  PickleValue p;
  p.kind = Kind::kTensor;
  p.tensor = std::move(t);
  return p;
}

class Machine {
 public:
  Machine(const uint8_t* data, size_t size, const PersistentLoader& loader, std::string source)
      : data_(data), size_(size), loader_(loader), source_(std::move(source)) {}

  PickleValue Run(size_t* consumed);

 private:
  [[noreturn]] void Fail(const std::string& what) const {
    throw InputError(source_, "pickle: " + what + " (at byte " + std::to_string(pos_) + ")");
  }
  const uint8_t* Take(size_t n) {
    if (n > size_ - pos_) Fail("truncated");
    const uint8_t* p = data_ + pos_;
    pos_ += n;
    return p;
  }
  template <typename T>
  T Read() {  // little-endian, as pickle writes its binary integers
    T v;
    std::memcpy(&v, Take(sizeof(T)), sizeof(T));
    return v;
  }
  std::string ReadString(size_t n) {
    const uint8_t* p = Take(n);
    return std::string(reinterpret_cast<const char*>(p), n);
  }
  std::string ReadLine() {
    std::string out;
    while (true) {
      const char c = static_cast<char>(*Take(1));
      if (c == '\n') return out;
      out.push_back(c);
    }
  }
  PickleValue Pop() {
    if (stack_.empty()) Fail("stack underflow");
    PickleValue v = std::move(stack_.back());
    stack_.pop_back();
    return v;
  }
  PickleValue& Top() {
    if (stack_.empty()) Fail("stack underflow");
    return stack_.back();
  }
  // The values above the topmost MARK, which is removed.
  PickleList PopToMark() {
    size_t m = stack_.size();
    while (m > 0 && stack_[m - 1].kind != Kind::kMark) --m;
    if (m == 0) Fail("no MARK on the stack");
    PickleList items(std::make_move_iterator(stack_.begin() + m),
                     std::make_move_iterator(stack_.end()));
    stack_.resize(m - 1);
    return items;
  }
  void Memoize(uint32_t key) { memo_[key] = Top(); }
  void Recall(uint32_t key) {
    const auto it = memo_.find(key);
    if (it == memo_.end()) Fail("memo key " + std::to_string(key) + " was never stored");
    stack_.push_back(it->second);
  }
  // Each value placed into a container (`parent`'s items or dict). Python's pickler fills a
  // container before it nests it in another, so a nested container is sealed: no container can
  // then come to contain itself (a cycle: never a state dict's, and a leak of shared_ptrs), and
  // the nesting height is exact and bounded (a deep tree would overflow the stack as it is
  // destroyed).
  void Nest(const PickleValue& parent, const PickleValue& child) {
    ContainerInfo& p = Info(parent);
    if (p.sealed)
      Fail("a container changed after it was nested in another (a recursive structure)");
    if (!child.items && !child.dict) return;
    ContainerInfo& c = Info(child);
    if (&c == &p) Fail("a container that contains itself");
    c.sealed = true;
    p.height = std::max(p.height, c.height + 1);
    if (p.height > kMaxNesting) {
      Fail("containers nested deeper than " + std::to_string(kMaxNesting) + " levels");
    }
  }
  void NestAll(const PickleValue& parent) {
    if (parent.items) {
      for (const PickleValue& v : *parent.items) Nest(parent, v);
    }
    if (parent.dict) {
      for (const auto& [k, v] : *parent.dict) Nest(parent, k), Nest(parent, v);
    }
  }
  struct ContainerInfo {
    std::shared_ptr<const void> keep;  // alive while unpickling: its address stays its own
    int height = 0;
    bool sealed = false;
  };
  ContainerInfo& Info(const PickleValue& v) {
    const std::shared_ptr<const void> key =
        v.items ? std::shared_ptr<const void>(v.items) : std::shared_ptr<const void>(v.dict);
    ContainerInfo& info = containers_[key.get()];  // references survive rehashing
    if (!info.keep) info.keep = key;
    return info;
  }
  static constexpr int kMaxNesting = 100;
  void PushGlobal(const std::string& module, const std::string& name);
  PickleValue Reduce(const PickleValue& callable, const PickleValue& args);
  PickleValue RebuildTensor(const PickleList& args);
  void SetItems(PickleValue& target, PickleList& kv);

  const uint8_t* data_;
  size_t size_;
  size_t pos_ = 0;
  const PersistentLoader& loader_;
  std::string source_;
  std::vector<PickleValue> stack_;
  std::unordered_map<uint32_t, PickleValue> memo_;
  std::unordered_map<const void*, ContainerInfo> containers_;
};

void Machine::PushGlobal(const std::string& module, const std::string& name) {
  const std::string full = module + "." + name;
  static const char* kAllowed[] = {
      "collections.OrderedDict",
      "torch._utils._rebuild_tensor_v2",
      "torch._utils._rebuild_parameter",
      "torch._utils._rebuild_parameter_with_state",
      "_codecs.encode",
      "torch.jit._pickle.restore_type_tag",
  };
  bool allowed =
      module == "torch" && name.size() > 7 && name.compare(name.size() - 7, 7, "Storage") == 0;
  for (const char* a : kAllowed) allowed = allowed || full == a;
  if (!allowed) Fail("refusing global " + full + " (not a tensor, storage or dict)");
  stack_.push_back(MakeString(full, Kind::kGlobal));
}

PickleValue Machine::RebuildTensor(const PickleList& args) {
  // _rebuild_tensor_v2(storage, storage_offset, size, stride, requires_grad, backward_hooks[,
  // metadata])
  if (args.size() < 4 || args[0].kind != Kind::kStorage || args[1].kind != Kind::kInt ||
      args[2].kind != Kind::kTuple || args[3].kind != Kind::kTuple) {
    Fail("malformed _rebuild_tensor_v2 arguments");
  }
  std::vector<int64_t> sizes, strides;
  for (const auto& v : *args[2].items) {
    if (v.kind != Kind::kInt) Fail("tensor size " + v.Describe() + " is not an integer");
    sizes.push_back(v.i);
  }
  for (const auto& v : *args[3].items) {
    if (v.kind != Kind::kInt) Fail("tensor stride " + v.Describe() + " is not an integer");
    strides.push_back(v.i);
  }
  if (sizes.size() != strides.size()) Fail("tensor size and stride differ in length");
  const int64_t offset = args[1].i;
  const at::Tensor& flat = args[0].tensor;
  // The last element's index, offset + sum (size - 1) * stride, must lie in the storage; the
  // sums are checked for overflow (a header's sizes are any 64-bit numbers).
  int64_t last = offset;
  bool empty = false, overflow = false;
  for (size_t d = 0; d < sizes.size(); ++d) {
    if (sizes[d] < 0 || strides[d] < 0) Fail("negative tensor size or stride");
    if (sizes[d] == 0) empty = true;
    int64_t step = 0;
    overflow = overflow || __builtin_mul_overflow(sizes[d] - (sizes[d] > 0), strides[d], &step) ||
               __builtin_add_overflow(last, step, &last);
  }
  if (!empty && overflow) Fail("tensor sizes and strides overflow 64 bits");
  if (!empty && (offset < 0 || last >= flat.numel())) {
    Fail("tensor reaches past its storage (element " + std::to_string(last) + " of " +
         std::to_string(flat.numel()) + ")");
  }

  return MakeTensor(flat.as_strided(sizes, strides, offset));
}

PickleValue Machine::Reduce(const PickleValue& callable, const PickleValue& args) {
  if (callable.kind != Kind::kGlobal || args.kind != Kind::kTuple) Fail("REDUCE of a non-global");
  const PickleList& a = *args.items;
  if (callable.s == "collections.OrderedDict") {
    PickleValue d = MakeDict();
    if (!a.empty() && a[0].kind == Kind::kList) {
      for (const auto& pair : *a[0].items) {
        if (pair.kind != Kind::kTuple || pair.items->size() != 2) Fail("malformed OrderedDict");
        d.dict->emplace_back((*pair.items)[0], (*pair.items)[1]);
      }
    }
    NestAll(d);
    return d;
  }
  if (callable.s == "torch._utils._rebuild_tensor_v2") return RebuildTensor(a);
  if (callable.s == "torch._utils._rebuild_parameter" ||
      callable.s == "torch._utils._rebuild_parameter_with_state") {
    if (a.empty() || a[0].kind != Kind::kTensor) Fail("malformed _rebuild_parameter");
    return a[0];
  }
  // LibTorch's torch::pickle_save tags typed containers with their type: restore_type_tag(obj,
  // "Dict[str, Any]") returns obj unchanged (the tag only matters to TorchScript).
  if (callable.s == "torch.jit._pickle.restore_type_tag") {
    if (a.empty()) Fail("malformed restore_type_tag");
    return a[0];
  }
  if (callable.s == "_codecs.encode") {  // protocol 2's way of writing bytes
    if (a.empty() || a[0].kind != Kind::kString) Fail("malformed _codecs.encode");
    std::string bytes;  // latin-1: each code point < 256 is one byte
    const std::string& u = a[0].s;
    for (size_t k = 0; k < u.size(); ++k) {
      const auto c = static_cast<uint8_t>(u[k]);
      if (c < 0x80) {
        bytes.push_back(static_cast<char>(c));
      } else if ((c & 0xE0) == 0xC0 && k + 1 < u.size()) {
        bytes.push_back(static_cast<char>(((c & 0x1F) << 6) | (u[++k] & 0x3F)));
      } else {
        Fail("_codecs.encode of a character outside latin-1");
      }
    }
    return MakeString(bytes, Kind::kBytes);
  }
  Fail("cannot call " + callable.s);
}

void Machine::SetItems(PickleValue& target, PickleList& kv) {
  if (target.kind != Kind::kDict) Fail("SETITEMS on a " + target.Describe());
  if (kv.size() % 2) Fail("odd number of SETITEMS values");
  for (size_t k = 0; k < kv.size(); k += 2) {
    Nest(target, kv[k]);
    Nest(target, kv[k + 1]);
    target.dict->emplace_back(std::move(kv[k]), std::move(kv[k + 1]));
  }
}

PickleValue Machine::Run(size_t* consumed) {
  while (true) {
    const uint8_t op = *Take(1);
    switch (op) {
      case 0x80:  // PROTO
        if (Read<uint8_t>() > 5) Fail("pickle protocol above 5");
        break;
      case 0x95:  // FRAME: an 8-byte length, informative only
        Read<uint64_t>();
        break;
      case '.': {  // STOP
        if (consumed) *consumed = pos_;
        return Pop();
      }
      case '(':  // MARK
        stack_.push_back(MakeString("", Kind::kMark));
        break;
      case 'N':
        stack_.push_back(PickleValue{});
        break;
      case 0x88:
      case 0x89: {  // NEWTRUE, NEWFALSE
        PickleValue v;
        v.kind = Kind::kBool;
        v.b = op == 0x88;
        stack_.push_back(v);
        break;
      }
      case 'J':
        stack_.push_back(MakeInt(Read<int32_t>()));
        break;
      case 'K':
        stack_.push_back(MakeInt(Read<uint8_t>()));
        break;
      case 'M':
        stack_.push_back(MakeInt(Read<uint16_t>()));
        break;
      case 0x8a:    // LONG1
      case 0x8b: {  // LONG4
        const size_t n = op == 0x8a ? Read<uint8_t>() : Read<uint32_t>();
        const std::string bytes = ReadString(n);
        if (n <= 8) {
          uint64_t u = 0;
          for (size_t k = 0; k < n; ++k) u |= static_cast<uint64_t>(uint8_t(bytes[k])) << (8 * k);
          if (n > 0 && n < 8 && (uint8_t(bytes[n - 1]) & 0x80)) u |= ~0ULL << (8 * n);  // sign
          stack_.push_back(MakeInt(static_cast<int64_t>(u)));
        } else {
          stack_.push_back(MakeString(bytes, Kind::kBigInt));
        }
        break;
      }
      case 'G': {  // BINFLOAT: big-endian double
        const uint8_t* p = Take(8);
        uint64_t u = 0;
        for (int k = 0; k < 8; ++k) u = (u << 8) | p[k];
        PickleValue v;
        v.kind = Kind::kFloat;
        std::memcpy(&v.f, &u, 8);
        stack_.push_back(v);
        break;
      }
      case 'X':  // BINUNICODE
        stack_.push_back(MakeString(ReadString(Read<uint32_t>())));
        break;
      case 0x8c:  // SHORT_BINUNICODE
        stack_.push_back(MakeString(ReadString(Read<uint8_t>())));
        break;
      case 0x8d:  // BINUNICODE8
        stack_.push_back(MakeString(ReadString(Read<uint64_t>())));
        break;
      case 'T':  // BINSTRING (Python 2 str)
        stack_.push_back(MakeString(ReadString(Read<uint32_t>())));
        break;
      case 'U':  // SHORT_BINSTRING
        stack_.push_back(MakeString(ReadString(Read<uint8_t>())));
        break;
      case 'B':
        stack_.push_back(MakeString(ReadString(Read<uint32_t>()), Kind::kBytes));
        break;
      case 'C':
        stack_.push_back(MakeString(ReadString(Read<uint8_t>()), Kind::kBytes));
        break;
      case 0x8e:
        stack_.push_back(MakeString(ReadString(Read<uint64_t>()), Kind::kBytes));
        break;
      case ')':
        stack_.push_back(MakeSequence(Kind::kTuple, {}));
        break;
      case 't':
        stack_.push_back(MakeSequence(Kind::kTuple, PopToMark()));
        NestAll(stack_.back());
        break;
      case 0x85:
      case 0x86:
      case 0x87: {  // TUPLE1..3
        const size_t n = op - 0x84;
        if (stack_.size() < n) Fail("stack underflow");
        PickleList items(std::make_move_iterator(stack_.end() - n),
                         std::make_move_iterator(stack_.end()));
        stack_.resize(stack_.size() - n);
        stack_.push_back(MakeSequence(Kind::kTuple, std::move(items)));
        NestAll(stack_.back());
        break;
      }
      case ']':
        stack_.push_back(MakeSequence(Kind::kList, {}));
        break;
      case 'l':
        stack_.push_back(MakeSequence(Kind::kList, PopToMark()));
        NestAll(stack_.back());
        break;
      case 'a': {  // APPEND
        PickleValue v = Pop();
        if (Top().kind != Kind::kList) Fail("APPEND to a non-list");
        Nest(Top(), v);
        Top().items->push_back(std::move(v));
        break;
      }
      case 'e': {  // APPENDS
        PickleList items = PopToMark();
        if (Top().kind != Kind::kList) Fail("APPENDS to a non-list");
        for (auto& v : items) {
          Nest(Top(), v);
          Top().items->push_back(std::move(v));
        }
        break;
      }
      case '}':
        stack_.push_back(MakeDict());
        break;
      case 'd': {
        PickleList kv = PopToMark();
        PickleValue d = MakeDict();
        SetItems(d, kv);
        stack_.push_back(std::move(d));
        break;
      }
      case 's': {  // SETITEM
        PickleValue value = Pop(), key = Pop();
        PickleList kv = {std::move(key), std::move(value)};
        SetItems(Top(), kv);
        break;
      }
      case 'u': {  // SETITEMS
        PickleList kv = PopToMark();
        SetItems(Top(), kv);
        break;
      }
      case 'q':
        Memoize(Read<uint8_t>());
        break;
      case 'r':
        Memoize(Read<uint32_t>());
        break;
      case 0x94:  // MEMOIZE
        Memoize(static_cast<uint32_t>(memo_.size()));
        break;
      case 'h':
        Recall(Read<uint8_t>());
        break;
      case 'j':
        Recall(Read<uint32_t>());
        break;
      case '0':
        Pop();
        break;
      case '1':
        PopToMark();
        break;
      case '2':
        stack_.push_back(Top());
        break;
      case 'c': {  // GLOBAL "module\nname\n"
        const std::string module = ReadLine();
        const std::string name = ReadLine();
        PushGlobal(module, name);
        break;
      }
      case 0x93: {  // STACK_GLOBAL
        const PickleValue name = Pop(), module = Pop();
        if (!name.IsString() || !module.IsString()) Fail("STACK_GLOBAL of non-strings");
        PushGlobal(module.s, name.s);
        break;
      }
      case 'R': {  // REDUCE
        const PickleValue args = Pop(), callable = Pop();
        stack_.push_back(Reduce(callable, args));
        break;
      }
      case 'b': {  // BUILD: the state of OrderedDict (_metadata) or Parameter is not needed
        Pop();
        Top();
        break;
      }
      case 'Q': {  // BINPERSID
        const PickleValue pid = Pop();
        if (pid.kind != Kind::kTuple) Fail("persistent id is not a tuple");
        PickleValue storage;
        storage.kind = Kind::kStorage;
        storage.tensor = loader_(*pid.items);
        stack_.push_back(std::move(storage));
        break;
      }
      default: {
        char hex[8];
        std::snprintf(hex, sizeof(hex), "0x%02x", op);
        Fail(std::string("unsupported opcode ") + hex);
      }
    }
  }
}

}  // namespace

PickleValue Unpickle(const uint8_t* data, size_t size, const PersistentLoader& load_persistent,
                     const std::string& source, size_t* consumed) {
  Machine machine(data, size, load_persistent, source);
  return machine.Run(consumed);
}

}  // namespace endoscale
