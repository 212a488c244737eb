#include "endoscale/io/output_folder.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>

#include "endoscale/core/errors.h"
#include "endoscale/core/scratch_dir_for_tests.h"

namespace endoscale {
namespace {

namespace fs = std::filesystem;

fs::path Fresh(const std::string& name) {
  return testing::AbsentScratchDir("endoscale_output_folder_" + name);
}

void Touch(const fs::path& p, const std::string& content = "x") { std::ofstream(p) << content; }

std::string Slurp(const fs::path& p) {
  std::ifstream in(p);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

std::string MessageOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(OutputFolder, NewAndEmptyFoldersAreMadeAndMarked) {
  const fs::path dir = Fresh("new") / "nested";
  PrepareOutputFolder(dir.string(), "run", {}, false);
  EXPECT_TRUE(fs::is_directory(dir));
  EXPECT_EQ(Slurp(dir / kOutputMarkerName), "endoscale run\n");
  // Its own outputs: written again (a re-run or --resume).
  Touch(dir / "x.json");
  EXPECT_NO_THROW(PrepareOutputFolder(dir.string(), "run", {}, false));
}

TEST(OutputFolder, AForeignNonEmptyFolderIsRefusedUnlessOverwrite) {
  const fs::path dir = Fresh("foreign");
  fs::create_directories(dir);
  Touch(dir / "notes.txt", "keep me");
  const std::string message =
      MessageOf([&] { PrepareOutputFolder(dir.string(), "run", {}, false); });
  EXPECT_NE(message.find(dir.string()), std::string::npos) << message;
  EXPECT_NE(message.find("--overwrite"), std::string::npos) << message;
  EXPECT_FALSE(fs::exists(dir / kOutputMarkerName));
  // Another command's outputs are foreign too.
  const fs::path synth = Fresh("other_command");
  PrepareOutputFolder(synth.string(), "synth", {}, false);
  Touch(synth / "000000.png");
  EXPECT_NE(MessageOf([&] {
              PrepareOutputFolder(synth.string(), "run", {}, false);
            }).find("endoscale synth"),
            std::string::npos);
  // --overwrite: written into, and nothing removed.
  PrepareOutputFolder(dir.string(), "run", {}, true);
  EXPECT_EQ(Slurp(dir / "notes.txt"), "keep me");
  EXPECT_EQ(Slurp(dir / kOutputMarkerName), "endoscale run\n");
}

TEST(OutputFolder, AnInputFolderOrAnInputFilesFolderIsRefusedEvenWithOverwrite) {
  const fs::path data = Fresh("inputs");
  fs::create_directories(data / "seq");
  Touch(data / "seq" / "000000.png");
  for (bool overwrite : {false, true}) {
    const std::string message = MessageOf([&] {
      PrepareOutputFolder((data / "seq").string(), "run", {(data / "seq").string()}, overwrite);
    });
    EXPECT_NE(message.find("input folder"), std::string::npos) << message;
    // The same folder spelled differently.
    EXPECT_NE(MessageOf([&] {
                PrepareOutputFolder((data / "seq" / ".").string(), "run", {(data / "seq").string()},
                                    overwrite);
              }),
              "");
    // A folder that holds an input file.
    EXPECT_NE(MessageOf([&] {
                PrepareOutputFolder((data / "seq").string(), "depth",
                                    {(data / "seq" / "000000.png").string()}, overwrite);
              }).find("000000.png"),
              std::string::npos);
  }
  EXPECT_FALSE(fs::exists(data / "seq" / kOutputMarkerName));
  // A sibling folder is fine.
  EXPECT_NO_THROW(
      PrepareOutputFolder((data / "out").string(), "run", {(data / "seq").string()}, false));
}

TEST(OutputFolder, AFileInTheWayAndAnOutputFileThatIsAnInputAreRefused) {
  const fs::path dir = Fresh("file");
  fs::create_directories(dir);
  Touch(dir / "f");
  EXPECT_THROW(PrepareOutputFolder((dir / "f").string(), "run", {}, true), InputError);
  EXPECT_THROW(CheckOutputIsNotAnInput((dir / "f").string(), {(dir / "." / "f").string()}),
               InputError);
  EXPECT_NO_THROW(CheckOutputIsNotAnInput((dir / "g").string(), {(dir / "f").string()}));
}

}  // namespace
}  // namespace endoscale
