#include "endoscale/checkpoint/checkpoint.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <zlib.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "endoscale/checkpoint/pickle.h"
#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

std::string Fixture(const std::string& name) {
  const char* root = std::getenv("ENDOSCALE_SOURCE_DIR");
  return std::string(root ? root : ".") + "/src/endoscale/checkpoint/testdata/" + name;
}

nlohmann::json Expected() {
  std::ifstream in(Fixture("expected.json"));
  return nlohmann::json::parse(in);
}

class CheckpointFormats : public ::testing::TestWithParam<std::string> {};

TEST_P(CheckpointFormats, ReadsEveryTensorWithItsShapeAndValues) {
  const Checkpoint c = LoadCheckpoint(Fixture("state_" + GetParam() + ".pth"));
  EXPECT_EQ(c.format, GetParam() == "zip" ? CheckpointFormat::kZip : CheckpointFormat::kLegacy);
  const StateDict s = ExtractStateDict(c);
  const nlohmann::json expected = Expected();
  ASSERT_EQ(s.tensors.size(), expected.size());
  for (const auto& [name, e] : expected.items()) {
    SCOPED_TRACE(name);
    ASSERT_TRUE(s.tensors.count(name));
    const at::Tensor t = s.tensors.at(name).to(at::kDouble).contiguous();
    const std::vector<int64_t> shape = e["shape"];
    EXPECT_EQ(t.sizes().vec(), shape);
    const std::vector<double> values = e["values"];
    ASSERT_EQ(t.numel(), static_cast<int64_t>(values.size()));
    for (size_t i = 0; i < values.size(); ++i) {
      EXPECT_NEAR(t.data_ptr<double>()[i], values[i], 1e-12) << i;
    }
  }
  EXPECT_EQ(s.tensors.at("bn.num_batches_tracked").scalar_type(), at::kLong);
  EXPECT_EQ(s.tensors.at("half").scalar_type(), at::kHalf);
  EXPECT_EQ(s.tensors.at("conv.bias").scalar_type(), at::kDouble);
}

TEST_P(CheckpointFormats, KeepsNonTensorEntries) {
  const StateDict s = ExtractStateDict(LoadCheckpoint(Fixture("state_" + GetParam() + ".pth")));
  using Kind = PickleValue::Kind;
  EXPECT_EQ(s.extras.at("height").kind, Kind::kInt);
  EXPECT_EQ(s.extras.at("height").i, 192);
  EXPECT_EQ(s.extras.at("negative").i, -300);
  EXPECT_EQ(s.extras.at("use_stereo").kind, Kind::kBool);
  EXPECT_FALSE(s.extras.at("use_stereo").b);
  EXPECT_EQ(s.extras.at("name").s, "fixture");
  EXPECT_DOUBLE_EQ(s.extras.at("ratio").f, 0.25);
  EXPECT_EQ(s.extras.at("big").kind, Kind::kBigInt);
  const PickleValue& sizes = s.extras.at("sizes");
  ASSERT_EQ(sizes.kind, Kind::kList);
  ASSERT_EQ(sizes.items->size(), 2u);
  EXPECT_EQ((*sizes.items)[1].kind, Kind::kTuple);
}

TEST_P(CheckpointFormats, ViewsOfOneStorageShareIt) {
  const StateDict s = ExtractStateDict(LoadCheckpoint(Fixture("state_" + GetParam() + ".pth")));
  const at::Tensor t = s.tensors.at("transposed");
  EXPECT_EQ(t.sizes().vec(), (std::vector<int64_t>{6, 4}));
  EXPECT_FALSE(t.is_contiguous());
  // row1 is base[1] = transposed[:, 1]
  EXPECT_TRUE(at::equal(s.tensors.at("row1"), t.select(1, 1)));
}

TEST_P(CheckpointFormats, UnwrapsModelAndStripsDataParallelPrefix) {
  const StateDict s = ExtractStateDict(LoadCheckpoint(Fixture("wrapped_" + GetParam() + ".pth")));
  EXPECT_TRUE(s.tensors.count("conv.weight"));
  EXPECT_FALSE(s.tensors.count("module.conv.weight"));
  const Checkpoint c = LoadCheckpoint(Fixture("wrapped_" + GetParam() + ".pth"));
  ASSERT_NE(c.root.Find("epoch"), nullptr);
  EXPECT_EQ(c.root.Find("epoch")->i, 3);
}

TEST_P(CheckpointFormats, RefusesArbitraryGlobals) {
  try {
    LoadCheckpoint(Fixture("evil_" + GetParam() + ".pth"));
    FAIL() << "a checkpoint calling os.system was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("refusing global"), std::string::npos) << e.what();
  }
}

INSTANTIATE_TEST_SUITE_P(ZipAndLegacy, CheckpointFormats, ::testing::Values("zip", "legacy"));

// float16 weights (the shipped depth model's) are converted exactly, whatever the layout, and
// odd sizes, infinities and subnormals included.
TEST(RequireTensor, HalfWeightsBecomeTheSameFloats) {
  at::manual_seed(5);
  StateDict s;
  s.source = "half.pth";
  at::Tensor half = (at::randn({7, 3, 5, 3}) * 100).to(at::kHalf);
  half.view(-1)[0] = std::numeric_limits<float>::infinity();
  half.view(-1)[1] = 1e-7f;  // subnormal in float16
  half.view(-1)[2] = -0.0f;
  s.tensors["contiguous"] = half;
  s.tensors["transposed"] = half.transpose(0, 1);
  for (const char* name : {"contiguous", "transposed"}) {
    const at::Tensor expected = s.tensors.at(name).to(at::kFloat);
    const at::Tensor got = RequireTensor(s, name, {});
    EXPECT_EQ(got.scalar_type(), at::kFloat) << name;
    EXPECT_TRUE(got.is_contiguous()) << name;
    EXPECT_EQ(got.sizes(), expected.sizes()) << name;
    EXPECT_TRUE(at::equal(got, expected)) << name;
  }
  EXPECT_EQ(RequireTensor(s, "contiguous", {}).view(-1)[0].item<float>(),
            std::numeric_limits<float>::infinity());
  EXPECT_TRUE(std::signbit(RequireTensor(s, "contiguous", {}).view(-1)[2].item<float>()));
}

TEST(RequireTensor, NamesMissingAndMisshapenParameters) {
  const StateDict s = ExtractStateDict(LoadCheckpoint(Fixture("state_zip.pth")));
  EXPECT_EQ(RequireTensor(s, "conv.weight", {2, 3, 3, 3}).scalar_type(), at::kFloat);
  try {
    RequireTensor(s, "conv.weight", {2, 3, 5, 5});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(
        std::string(e.what()).find("conv.weight has shape [2, 3, 3, 3], expected [2, 3, 5, 5]"),
        std::string::npos)
        << e.what();
  }
  try {
    RequireTensor(s, "encoder.conv1.weight", {});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("parameter encoder.conv1.weight is missing"),
              std::string::npos);
  }
}

TEST(LoadCheckpoint, RejectsMissingTruncatedAndForeignFiles) {
  EXPECT_THROW(LoadCheckpoint("/nonexistent/encoder.pth"), InputError);
  const std::string dir = ::testing::TempDir();
  // A truncated legacy file.
  std::ifstream in(Fixture("state_legacy.pth"), std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), {});
  for (size_t cut : {size_t{5}, bytes.size() / 2, bytes.size() - 3}) {
    std::ofstream(dir + "/cut.pth", std::ios::binary) << bytes.substr(0, cut);
    EXPECT_THROW(LoadCheckpoint(dir + "/cut.pth"), InputError) << cut;
  }
  std::ofstream(dir + "/text.pth") << "not a checkpoint";
  EXPECT_THROW(LoadCheckpoint(dir + "/text.pth"), InputError);
  // A state dict that is not a dict.
  EXPECT_THROW(ExtractStateDict(Checkpoint{}), InputError);
}

// Hostile files, made byte by byte: the pickle opcodes of torch.save's legacy format, and a
// zip archive of stored entries.
std::string Le(uint64_t v, int bytes) {
  std::string s;
  for (int i = 0; i < bytes; ++i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
  return s;
}
std::string Unicode(const std::string& s) { return "X" + Le(s.size(), 4) + s; }

// A legacy checkpoint {'w': tensor of `numel` floats (storage "0")} whose storage holds
// `stored` floats.
std::string LegacyCheckpoint(uint64_t numel, uint64_t stored) {
  const std::string p2 = "\x80\x02";
  std::string b;
  b += p2 + "\x8a\x0a" + std::string("\x6c\xfc\x9c\x46\xf9\x20\x6a\xa8\x50\x19", 10) + ".";
  b += p2 + "M" + Le(1001, 2) + ".";
  b += p2 + "}.";
  b += p2 + "}" + Unicode("w") + "ctorch._utils\n_rebuild_tensor_v2\n(" + "(" + Unicode("storage") +
       "ctorch\nFloatStorage\n" + Unicode("0") + Unicode("cpu") + "\x8a\x08" + Le(numel, 8) +
       "tQK" + std::string(1, '\0') + "K\x02\x85K\x01\x85\x89tRs.";
  b += p2 + "]" + Unicode("0") + "a.";
  b += Le(stored, 8) + std::string(4 * stored, '\0');
  return b;
}

uint32_t Crc32(const std::string& data) {  // zip's CRC-32, as the reader checks it
  return static_cast<uint32_t>(
      crc32(0, reinterpret_cast<const Bytef*>(data.data()), static_cast<uInt>(data.size())));
}

// A zip archive of stored entries (name, content), as torch.save writes them (with its version
// record); `claim` overrides the first entry's stated size when non-zero.
std::string StoredZip(std::vector<std::pair<std::string, std::string>> entries,
                      uint32_t claim = 0) {
  entries.insert(entries.begin() + 1, {"archive/version", "3\n"});
  std::string local, central;
  for (size_t i = 0; i < entries.size(); ++i) {
    const auto& [name, data] = entries[i];
    const uint32_t offset = static_cast<uint32_t>(local.size());
    const uint32_t size = i == 0 && claim ? claim : static_cast<uint32_t>(data.size());
    const uint32_t uncompressed = size;
    const uint32_t crc = Crc32(data);
    local += "PK\x03\x04" + Le(20, 2) + Le(0, 2) + Le(0, 2) + Le(0, 4) + Le(crc, 4) + Le(size, 4) +
             Le(uncompressed, 4) + Le(name.size(), 2) + Le(0, 2) + name + data;
    central += "PK\x01\x02" + Le(20, 2) + Le(20, 2) + Le(0, 2) + Le(0, 2) + Le(0, 4) + Le(crc, 4) +
               Le(size, 4) + Le(uncompressed, 4) + Le(name.size(), 2) + Le(0, 2) + Le(0, 2) +
               Le(0, 2) + Le(0, 2) + Le(0, 4) + Le(offset, 4) + name;
  }
  return local + central + "PK\x05\x06" + Le(0, 2) + Le(0, 2) + Le(entries.size(), 2) +
         Le(entries.size(), 2) + Le(central.size(), 4) + Le(local.size(), 4) + Le(0, 2);
}

std::string WriteBytes(const std::string& name, const std::string& bytes) {
  const std::string path = ::testing::TempDir() + "/" + name;
  std::ofstream(path, std::ios::binary) << bytes;
  return path;
}

std::string LoadError(const std::string& path) {
  try {
    LoadCheckpoint(path);
  } catch (const InputError& e) {
    return e.what();
  }
  return "(loaded)";
}

TEST(LoadCheckpoint, HostileSizesAreRefusedBeforeAnyAllocation) {
  // The hand-made file is a checkpoint: it loads when its sizes are honest...
  const StateDict honest =
      ExtractStateDict(LoadCheckpoint(WriteBytes("honest.pth", LegacyCheckpoint(2, 2))));
  EXPECT_EQ(honest.tensors.at("w").numel(), 2);
  // ...and a storage claiming 10^10 elements (40 GB) in a file of a few hundred bytes is an
  // error that says so, not an allocation.
  EXPECT_NE(LoadError(WriteBytes("huge.pth", LegacyCheckpoint(10'000'000'000ULL, 2)))
                .find("claims 10000000000 elements"),
            std::string::npos);
  EXPECT_NE(LoadError(WriteBytes("negative.pth", LegacyCheckpoint(~0ULL, 2))).find("claims -1"),
            std::string::npos);
  // A zip entry claiming more bytes than the file holds.
  const std::string pkl = "\x80\x02}.";
  EXPECT_NE(
      LoadError(WriteBytes("claim.pth", StoredZip({{"archive/data.pkl", pkl}}, 2'000'000'000)))
          .find("claims 2000000000 bytes, more than the file holds"),
      std::string::npos);
}

TEST(LoadCheckpoint, ZipEntriesOutsideTheArchiveAreRefused) {
  const std::string pkl = "\x80\x02}.";
  // The same archive with honest names is read (an empty state dict: refused as such later).
  EXPECT_NO_THROW(LoadCheckpoint(WriteBytes("plain.pth", StoredZip({{"archive/data.pkl", pkl}}))));
  for (const std::string bad :
       {"../evil", "archive/../../evil", "/etc/passwd", "archive/..", "C:/evil"}) {
    SCOPED_TRACE(bad);
    const std::string error =
        LoadError(WriteBytes("bad.pth", StoredZip({{"archive/data.pkl", pkl}, {bad, "x"}})));
    EXPECT_NE(error.find("is not a relative path inside the archive"), std::string::npos) << error;
  }
}

std::string UnpickleError(const std::string& program) {
  const PersistentLoader none = [](const PickleList&) -> at::Tensor {
    throw InputError("test", "no storage");
  };
  try {
    Unpickle(reinterpret_cast<const uint8_t*>(program.data()), program.size(), none, "test");
  } catch (const InputError& e) {
    return e.what();
  }
  return "(unpickled)";
}

TEST(Unpickle, CyclesAndDeepNestingAreRefused) {
  // A list appended to itself (memo 0 recalled): a cycle.
  EXPECT_NE(UnpickleError(std::string("\x80\x02]q\x00h\x00", 7) + "a.").find("contains itself"),
            std::string::npos);
  // A list changed after it was nested in another: the way to a longer cycle.
  EXPECT_NE(UnpickleError(std::string("\x80\x02]q\x00]q\x01", 8) + "ah\x01"
                                                                   "K\x05"
                                                                   "a.")
                .find("changed after it was nested"),
            std::string::npos);
  // 150 lists, each appended to the one below: nested deeper than 100.
  const std::string deep = "\x80\x02" + std::string(150, ']') + std::string(149, 'a') + ".";
  EXPECT_NE(UnpickleError(deep).find("nested deeper than 100"), std::string::npos);
  // 50 levels are fine, and so is one list shared by two others (a DAG, as the memo gives).
  const std::string ok = "\x80\x02" + std::string(50, ']') + std::string(49, 'a') + ".";
  EXPECT_EQ(UnpickleError(ok), "(unpickled)");
  EXPECT_EQ(UnpickleError(std::string("\x80\x02]q\0]h\0a]h\0a\x86.", 15)), "(unpickled)");
}

// What fuzz/fuzz_checkpoint and fuzz_unpickle found (fuzz/regressions): archives on which
// LibTorch's zip reader leaked (now read by this reader), and a pickle that built a cycle.
// Each is an InputError (the sanitizer suite runs these files under LeakSanitizer too).
TEST(LoadCheckpoint, FilesTheFuzzersFoundAreInputErrors) {
  const char* root = std::getenv("ENDOSCALE_SOURCE_DIR");
  const std::string dir = std::string(root ? root : ".") + "/fuzz/regressions/";
  for (const char* name : {"checkpoint/reader_leak_1.pth", "checkpoint/reader_leak_2.pth"}) {
    EXPECT_THROW(LoadCheckpoint(dir + name), InputError) << name;
  }
  std::ifstream in(dir + "unpickle/cycle_leak.pkl", std::ios::binary);
  const std::string cycle((std::istreambuf_iterator<char>(in)), {});
  ASSERT_FALSE(cycle.empty());
  EXPECT_NE(UnpickleError(cycle), "(unpickled)");
}

}  // namespace
}  // namespace endoscale
