#include "cli_vocabulary.h"

#include <gtest/gtest.h>

#include <CLI/CLI.hpp>
#include <functional>
#include <map>
#include <vector>

#include "commands.h"
#include "endoscale/pose/instrument_pose.h"
#include "endoscale/run/run_pipeline.h"
#include "endoscale/segmentation/segmenter.h"
#include "endoscale/train/depth_training.h"
#include "endoscale/train/seg_training.h"

namespace endoscale::app {
namespace {

// Whether `app` or one of its subcommands (`train depth`, `train seg`) has option `flag`.
bool HasOption(const CLI::App& app, const std::string& flag) {
  for (const CLI::Option* option : app.get_options()) {
    for (const std::string& name : option->get_lnames()) {
      if ("--" + name == flag) return true;
    }
  }
  for (const CLI::App* sub : app.get_subcommands({})) {
    if (HasOption(*sub, flag)) return true;
  }
  return false;
}

// Every flag the table names is an option of each command it lists: a renamed flag cannot
// leave the messages naming one that no longer exists.
TEST(CliVocabulary, EveryMappedFlagIsAnOptionOfItsCommands) {
  CLI::App app;
  std::map<std::string, std::function<int()>> runners;
  for (const Command& command : {PoseCommand(), SegmentCommand(), DepthCommand(), RunCommand(),
                                 SynthCommand(), EvalCommand(), TrainCommand(), DemoCommand()}) {
    runners[command.name] = command.setup(*app.add_subcommand(command.name, ""));
  }
  for (const FieldFlag& entry : FieldFlags()) {
    ASSERT_FALSE(entry.commands.empty()) << entry.field;
    for (const std::string& command : entry.commands) {
      const CLI::App* sub = nullptr;
      for (const CLI::App* s : app.get_subcommands({})) {
        if (s->get_name() == command) sub = s;
      }
      ASSERT_NE(sub, nullptr) << command;
      EXPECT_TRUE(HasOption(*sub, entry.flag))
          << command << " has no " << entry.flag << " for " << entry.field;
    }
  }
}

TEST(CliVocabulary, LibraryFieldsReadAsTheCommandsFlags) {
  RunOptions options;
  options.input = "in";
  options.camera_path = "camera.yaml";
  options.output_dir = "out";
  options.relative_depth = "maps";
  options.mask = "masks";
  options.every = 0;
  try {
    options.Check();
    FAIL() << "every = 0 accepted";
  } catch (const OptionError& e) {
    EXPECT_EQ(e.field(), "RunOptions.every");
    EXPECT_EQ(std::string(e.what()), "RunOptions.every: must be >= 1");
    EXPECT_EQ(CommandLineMessage("run", e), "--every: must be >= 1");
  }
  // One field, two spellings: the segmenter's weights are --weights in `segment`, --seg-weights
  // where --weights is the depth model's.
  EXPECT_EQ(FlagForField("segment", "SegmenterOptions.weights"), "--weights");
  EXPECT_EQ(FlagForField("run", "SegmenterOptions.weights"), "--seg-weights");
  // A field without a flag in that command keeps the library's name.
  const OptionError unmapped("InstrumentPoseOptions.radius_mm", "must be positive");
  EXPECT_EQ(CommandLineMessage("eval", unmapped),
            "InstrumentPoseOptions.radius_mm: must be positive");
  EXPECT_EQ(CommandLineMessage("pose", unmapped), "--radius-mm: must be positive");
}

// The trainings' Check()s build their field names ("SegTrainingOptions." + field), which
// tests/option_flags.py cannot see: each refusal they make reads as a flag of `train`.
template <typename Options>
void ExpectEveryRefusalNamesAFlag(const std::vector<std::function<void(Options&)>>& breaks) {
  for (size_t i = 0; i < breaks.size(); ++i) {
    Options o;
    o.data_dir = "data";
    o.out_dir = "out";
    breaks[i](o);
    try {
      o.Check();
      ADD_FAILURE() << "break " << i << " accepted";
    } catch (const OptionError& e) {
      EXPECT_EQ(CommandLineMessage("train", e).rfind("--", 0), 0u) << e.what();
    }
  }
}

TEST(CliVocabulary, TrainingRefusalsNameTheirFlags) {
  using train::DepthTrainingOptions;
  using train::SegTrainingOptions;
  ExpectEveryRefusalNamesAFlag<DepthTrainingOptions>({
      [](auto& o) { o.data_dir.clear(); },
      [](auto& o) { o.out_dir.clear(); },
      [](auto& o) { o.epochs = 0; },
      [](auto& o) { o.batch = 0; },
      [](auto& o) {
        o.size = {100, 64};
      },
      [](auto& o) { o.learning_rate = 0; },
      [](auto& o) { o.lr_step_epochs = -1; },
      [](auto& o) { o.warmup_steps = -1; },
      [](auto& o) { o.pose_learning_rate = -1; },
      [](auto& o) { o.threads = -1; },
      [](auto& o) { o.smoothness_weight = -1; },
      [](auto& o) { o.supervised_weight = -1; },
      [](auto& o) { o.shaft_weight = -1; },
      [](auto& o) { o.photometric_weight = -1; },
      [](auto& o) { o.photometric_weight = 0; },
      [](auto& o) {
        o.layout = TrainingLayout::kVideo;
        o.calibration = "camera.yaml";
        o.shaft_weight = 1;
      },
      [](auto& o) {
        o.layout = TrainingLayout::kVideo;
        o.calibration = "camera.yaml";
        o.mask_instruments = true;
      },
      [](auto& o) { o.min_depth = 0; },
      [](auto& o) { o.max_gt_mm = 0; },
      [](auto& o) { o.max_samples = -1; },
      [](auto& o) { o.min_flow_percent = -1; },
      [](auto& o) { o.freeze_depth = true; },
      [](auto& o) { o.split.val_fraction = 1; },
      [](auto& o) { o.split.val_file = "val_files.txt"; },
      [](auto& o) {
        o.layout = TrainingLayout::kVideo;
        o.calibration = "camera.yaml";
        o.supervised_weight = 1;
      },
      [](auto& o) { o.layout = TrainingLayout::kVideo; },
  });
  ExpectEveryRefusalNamesAFlag<SegTrainingOptions>({
      [](auto& o) { o.data_dir.clear(); },
      [](auto& o) { o.out_dir.clear(); },
      [](auto& o) { o.epochs = 0; },
      [](auto& o) { o.batch = 0; },
      [](auto& o) {
        o.size = {100, 80};
      },
      [](auto& o) { o.learning_rate = 0; },
      [](auto& o) { o.lr_step_epochs = -1; },
      [](auto& o) { o.threads = -1; },
      [](auto& o) { o.max_frames = -1; },
  });
}

TEST(CliVocabulary, PresetsSetSizesTheUserDidNotGive) {
  std::string size, fuse;
  ApplyPreset("fast", size, fuse);
  EXPECT_EQ(size, "");  // the network's defaults: its training size, one pass
  EXPECT_EQ(fuse, "");
  ApplyPreset("paper", size, fuse);
  EXPECT_EQ(size, "320x256");
  EXPECT_EQ(fuse, "480x384");
  std::string own_size = "640x512", own_fuse;
  ApplyPreset("paper", own_size, own_fuse);
  EXPECT_EQ(own_size, "640x512");  // an explicit --size wins
  EXPECT_EQ(own_fuse, "480x384");
  EXPECT_THROW(ApplyPreset("fastest", size, fuse), InputError);
}

TEST(CliVocabulary, SizesParse) {
  EXPECT_EQ(ParseSize("480x384", "--size"), cv::Size(480, 384));
  EXPECT_THROW(ParseSize("480by384", "--size"), InputError);
  EXPECT_THROW(ParseSize("x384", "--size"), InputError);
}

}  // namespace
}  // namespace endoscale::app
