#include "endoscale/io/files.h"

#include <gtest/gtest.h>
#include <unistd.h>
#include <zlib.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "endoscale/core/errors.h"
#include "endoscale/core/scratch_dir_for_tests.h"

namespace endoscale {
namespace {

TEST(Files, AtomicWritesLeaveNoTemporaryAndRoundTripFloatTiff) {
  const auto dir = testing::ScratchDir("endoscale_io_test");
  const std::string path = (dir / "d.tiff").string();
  cv::Mat depth(4, 5, CV_32F, cv::Scalar(42.25f));
  WriteImageAtomic(path, depth);
  EXPECT_FALSE(std::filesystem::exists(path + ".tmp"));
  const cv::Mat back = ReadImageFile(path, cv::IMREAD_UNCHANGED);
  ASSERT_EQ(back.type(), CV_32F);
  EXPECT_EQ(back.at<float>(3, 4), 42.25f);
  WriteFileAtomic((dir / "t.json").string(), "{}\n");
  EXPECT_THROW(ReadImageFile((dir / "missing.png").string(), cv::IMREAD_COLOR), InputError);
  EXPECT_THROW(ReadImageFile((dir / "t.json").string(), cv::IMREAD_COLOR), InputError);
  std::filesystem::remove_all(dir);
}

TEST(Files, DigestsChangeWithContentAndNamesAndAreStable) {
  const auto dir = testing::ScratchDir("endoscale_digest_test");
  std::filesystem::create_directories(dir / "model");
  std::ofstream(dir / "model" / "a.pth") << "weights";
  std::ofstream(dir / "model" / "b.pth") << "more";
  const std::string folder = FileDigest((dir / "model").string());
  EXPECT_EQ(folder.rfind("fnv1a64:", 0), 0u);
  EXPECT_EQ(folder.size(), 8u + 16u);
  EXPECT_EQ(FileDigest((dir / "model").string()), folder);
  // FNV-1a 64 of "weights" (offset 14695981039346656037, prime 1099511628211), computed in
  // Python.
  EXPECT_EQ(FileDigest((dir / "model" / "a.pth").string()), "fnv1a64:b1494b6ef08a411e");
  std::ofstream(dir / "model" / "b.pth") << "More";
  EXPECT_NE(FileDigest((dir / "model").string()), folder);
  // Only the named files: another file beside them does not change the digest.
  const std::string named = FileDigest((dir / "model").string(), {"a.pth", "absent.pth"});
  std::ofstream(dir / "model" / "README.md") << "a model card";
  EXPECT_EQ(FileDigest((dir / "model").string(), {"a.pth", "absent.pth"}), named);
  EXPECT_NE(FileDigest((dir / "model").string(), {"a.pth", "b.pth"}), named);
  EXPECT_THROW(FileDigest((dir / "missing").string()), InputError);
  std::filesystem::remove_all(dir);
}

// Image headers claiming 10^10 pixels (100000 x 100000): an InputError naming the file, no
// crash, no 10 GB image. (The allocation is OpenCV's to refuse: imread checks a header's size
// against CV_IO_MAX_IMAGE_PIXELS, 2^30, before it decodes; this shows the outcome, not that
// order.) The files are made byte by byte: a PNG (IHDR with its CRC) and a little-endian TIFF.
std::string Be32(uint32_t v) {
  return {static_cast<char>(v >> 24), static_cast<char>(v >> 16), static_cast<char>(v >> 8),
          static_cast<char>(v)};
}
std::string LeBytes(uint32_t v, int n) {
  std::string s;
  for (int i = 0; i < n; ++i) s.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
  return s;
}

TEST(Files, TemporaryPathsAreUniqueAcrossThreadsAndNameTheProcess) {
  // Four threads at once, as runs of a protocol side by side: every path is its own.
  std::vector<std::vector<std::string>> per_thread(4);
  std::vector<std::thread> threads;
  for (auto& paths : per_thread) {
    threads.emplace_back([&paths] {
      for (int i = 0; i < 250; ++i)
        paths.push_back(UniqueTemporaryPath("endoscale_scratch", ".mp4"));
    });
  }
  for (std::thread& t : threads) t.join();
  std::set<std::string> all;
  for (const auto& paths : per_thread) all.insert(paths.begin(), paths.end());
  EXPECT_EQ(all.size(), 1000u);
  const std::filesystem::path one(*all.begin());
  EXPECT_EQ(one.parent_path(), (std::filesystem::temp_directory_path() / "x").parent_path());
  EXPECT_EQ(one.extension(), ".mp4");
  // Another process (another pid) gets other names for the same stem.
  EXPECT_NE(one.filename().string().find("_" + std::to_string(::getpid()) + "_"), std::string::npos)
      << one;
}

// The names FilesBelow gives, relative to `root` and sorted.
std::vector<std::string> RelativeNames(const std::filesystem::path& root) {
  std::vector<std::string> names;
  for (const std::string& path : FilesBelow(root.string()))
    names.push_back(std::filesystem::path(path).lexically_relative(root).generic_string());
  std::sort(names.begin(), names.end());
  return names;
}

// A merged dataset is a folder of links to other datasets' sequences (scripts/merge_synth.py).
TEST(Files, FilesBelowFollowFolderLinksButNotLoops) {
  namespace fs = std::filesystem;
  const auto dir = testing::ScratchDir("endoscale_io_files_below");
  fs::create_directories(dir / "elsewhere" / "seq" / "deeper");
  std::ofstream(dir / "elsewhere" / "seq" / "0000.png") << "x";
  std::ofstream(dir / "elsewhere" / "seq" / "deeper" / "0001.png") << "x";
  fs::create_directories(dir / "merged");
  fs::create_directory_symlink(dir / "elsewhere" / "seq", dir / "merged" / "a");
  fs::create_directory_symlink(dir / "elsewhere" / "seq", dir / "merged" / "b");   // twice
  fs::create_directory_symlink(dir / "merged", dir / "elsewhere" / "seq" / "up");  // a loop
  fs::create_symlink(dir / "missing.png", dir / "merged" / "broken.png");
  EXPECT_EQ(RelativeNames(dir / "merged"),
            (std::vector<std::string>{"a/0000.png", "a/deeper/0001.png", "b/0000.png",
                                      "b/deeper/0001.png", "broken.png"}));
  // A trailing separator names the same folder.
  EXPECT_EQ(RelativeNames((dir / "merged").string() + "/").size(), 5u);
  EXPECT_THROW(FilesBelow((dir / "merged" / "broken.png").string()), InputError);
  EXPECT_THROW(FilesBelow((dir / "nothing").string()), InputError);
}

TEST(Files, ImageHeadersClaimingTenBillionPixelsAreRefused) {
  const uint32_t side = 100000;
  std::string ihdr = "IHDR" + Be32(side) + Be32(side) + std::string("\x08\x00\x00\x00\x00", 5);
  const auto crc = static_cast<uint32_t>(
      crc32(0, reinterpret_cast<const Bytef*>(ihdr.data()), static_cast<uInt>(ihdr.size())));
  // An empty IDAT after the header: libpng reads the header up to it, as for any real PNG.
  const auto idat_crc = static_cast<uint32_t>(crc32(0, reinterpret_cast<const Bytef*>("IDAT"), 4));
  const std::string png = std::string("\x89PNG\r\n\x1a\n", 8) + Be32(13) + ihdr + Be32(crc) +
                          Be32(0) + "IDAT" + Be32(idat_crc) + Be32(0) + "IEND" + Be32(0xAE426082);
  // TIFF: width, length, 8 bits, no compression, grey, one strip at offset 8 of 0 bytes.
  std::string tiff = std::string("II*\0", 4) + LeBytes(8, 4) + LeBytes(9, 2);
  const auto entry = [](uint16_t tag, uint16_t type, uint32_t value) {
    return LeBytes(tag, 2) + LeBytes(type, 2) + LeBytes(1, 4) + LeBytes(value, 4);
  };
  tiff += entry(256, 4, side) + entry(257, 4, side) + entry(258, 3, 8) + entry(259, 3, 1) +
          entry(262, 3, 1) + entry(273, 4, 8) + entry(277, 3, 1) + entry(278, 4, side) +
          entry(279, 4, 0) + LeBytes(0, 4);
  for (const auto& [name, bytes] : {std::pair<std::string, std::string>{"huge.png", png},
                                    std::pair<std::string, std::string>{"huge.tiff", tiff}}) {
    SCOPED_TRACE(name);
    const std::string path = ::testing::TempDir() + "/" + name;
    std::ofstream(path, std::ios::binary) << bytes;
    try {
      ReadImageFile(path, cv::IMREAD_UNCHANGED);
      ADD_FAILURE() << "decoded";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace endoscale
