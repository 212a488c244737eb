#include "endoscale/synth/synth_dataset.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "endoscale/core/calibration_io.h"
#include "endoscale/core/errors.h"
#include "endoscale/core/scratch_dir_for_tests.h"

namespace endoscale {
namespace {

namespace fs = std::filesystem;

nlohmann::json ReadJson(const fs::path& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

TEST(WriteSynthDataset, WritesTheLayoutTheOtherCommandsRead) {
  const fs::path out = testing::AbsentScratchDir("endoscale_synth_dataset_test");
  SynthDatasetOptions o;
  o.out_dir = out.string();
  o.sequences = 3;
  o.frames = 2;
  o.sequence.width = 160;
  o.sequence.height = 128;
  o.sequence.min_instruments = o.sequence.max_instruments = 2;
  int last = 0;
  const SynthDatasetSummary summary = WriteSynthDataset(o, [&](int done, int total) {
    EXPECT_EQ(total, 6);
    last = done;
  });
  EXPECT_EQ(last, 6);
  EXPECT_EQ(summary.frames_written, 6);
  const nlohmann::json splits = ReadJson(out / "splits.json");
  EXPECT_EQ(splits["train"].size() + splits["val"].size() + splits["test"].size(), 3u);
  EXPECT_EQ(splits["test"].size(), 1u);
  EXPECT_EQ(splits["val"].size(), 1u);
  // It says how it was rendered.
  const nlohmann::json& with = splits["rendered_with"];
  EXPECT_EQ(with["width"], 160);
  EXPECT_EQ(with["look"], "classic");
  EXPECT_EQ(with["camera_motion"], "wander");
  EXPECT_EQ(with["codec"], "none");
  EXPECT_EQ(with["max_tubes"], 0);
  EXPECT_EQ(with["instruments"], nlohmann::json({2, 2}));
  EXPECT_EQ(with["noise"], true);

  const fs::path seq = out / "seq_001";
  const Camera camera = LoadCamera((seq / "camera.yaml").string());
  EXPECT_EQ(camera.width(), 160);
  const cv::Mat image = cv::imread((seq / "000001.png").string(), cv::IMREAD_UNCHANGED);
  const cv::Mat depth = cv::imread((seq / "000001.depth.tiff").string(), cv::IMREAD_UNCHANGED);
  const cv::Mat mask = cv::imread((seq / "000001.mask.png").string(), cv::IMREAD_UNCHANGED);
  const cv::Mat ids = cv::imread((seq / "000001.instances.png").string(), cv::IMREAD_UNCHANGED);
  EXPECT_EQ(image.type(), CV_8UC3);
  EXPECT_EQ(depth.type(), CV_32F);
  EXPECT_EQ(mask.type(), CV_8U);
  EXPECT_EQ(ids.type(), CV_8U);
  double max_label = 0;
  cv::minMaxLoc(mask, nullptr, &max_label);
  EXPECT_LE(max_label, 3);

  // The record is the sequence's state: same tip and axis, unit axis, 4x4 pose.
  const nlohmann::json record = ReadJson(seq / "000001.json");
  const SynthSequence sequence(o.sequence, SequenceSeed(o.seed, 1));
  const SynthFrameState state = sequence.State(1);
  ASSERT_EQ(record["instruments"].size(), 2u);
  for (int i = 0; i < 2; ++i) {
    const auto& j = record["instruments"][i];
    EXPECT_EQ(j["id"], i);
    EXPECT_DOUBLE_EQ(j["radius_mm"].get<double>(), 4.5);
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(j["tip_mm"][k].get<double>(), state.instruments[i].tip_cam[k], 1e-9);
      EXPECT_NEAR(j["axis_direction"][k].get<double>(), state.instruments[i].axis_direction_cam[k],
                  1e-12);
    }
  }
  EXPECT_EQ(ReadSplit(out.string(), "test"), splits["test"].get<std::vector<std::string>>());
  EXPECT_TRUE(ReadSplit(out.string(), "no_such_split").empty());
  EXPECT_EQ(SequenceFrameStems(seq.string()), (std::vector<std::string>{"000000", "000001"}));
  EXPECT_THROW(SequenceFrameStems((out / "missing").string()), InputError);
  ASSERT_EQ(record["world_from_cam"].size(), 16u);
  EXPECT_EQ(record["world_from_cam"][15].get<double>(), 1.0);
  fs::remove_all(out);
}

TEST(WriteSynthDataset, H264ChangesTheImagesAndNotTheTruth) {
  SynthDatasetOptions o;
  o.sequences = 1;
  o.frames = 4;
  o.sequence.width = 160;
  o.sequence.height = 128;
  o.out_dir = testing::AbsentScratchDir("endoscale_synth_dataset_plain").string();
  WriteSynthDataset(o);
  const fs::path plain = o.out_dir;
  o.h264 = true;
  o.out_dir = testing::AbsentScratchDir("endoscale_synth_dataset_h264").string();
  WriteSynthDataset(o);
  const fs::path coded = o.out_dir;
  for (const char* stem : {"seq_000/000000", "seq_000/000003"}) {
    const std::string s = stem;
    const cv::Mat a = cv::imread((plain / (s + ".png")).string(), cv::IMREAD_COLOR);
    const cv::Mat b = cv::imread((coded / (s + ".png")).string(), cv::IMREAD_COLOR);
    ASSERT_EQ(a.size(), b.size()) << stem;
    EXPECT_GT(cv::norm(a, b, cv::NORM_L1), 0) << stem;
    EXPECT_GT(cv::PSNR(a, b), 25) << stem;
    for (const char* truth : {".depth.tiff", ".mask.png"}) {
      const cv::Mat ta = cv::imread((plain / (s + truth)).string(), cv::IMREAD_UNCHANGED);
      const cv::Mat tb = cv::imread((coded / (s + truth)).string(), cv::IMREAD_UNCHANGED);
      EXPECT_EQ(cv::norm(ta, tb, cv::NORM_INF), 0) << stem << truth;
    }
  }
  EXPECT_FALSE(fs::exists(coded / "seq_000" / "through_h264.mp4"));
}

TEST(WriteSynthDataset, RejectsBadOptionsByName) {
  SynthDatasetOptions o;
  EXPECT_THROW(WriteSynthDataset(o), InputError);  // no --out
  o.out_dir = "/tmp/x";
  o.frames = 0;
  try {
    WriteSynthDataset(o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("SynthDatasetOptions.frames"), std::string::npos);
  }
}

TEST(SequenceSeed, DiffersBetweenSequencesAndSeeds) {
  EXPECT_NE(SequenceSeed(1, 0), SequenceSeed(1, 1));
  EXPECT_NE(SequenceSeed(1, 0), SequenceSeed(2, 0));
  EXPECT_EQ(SequenceSeed(5, 3), SequenceSeed(5, 3));
  EXPECT_EQ(FrameStem(42), "000042");
}

}  // namespace
}  // namespace endoscale
