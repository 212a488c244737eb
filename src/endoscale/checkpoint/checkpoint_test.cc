#include "endoscale/checkpoint/checkpoint.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>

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

}  // namespace
}  // namespace endoscale
