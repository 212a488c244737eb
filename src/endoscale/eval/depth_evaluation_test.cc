#include "endoscale/eval/depth_evaluation.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "endoscale/core/scratch_dir_for_tests.h"

namespace endoscale {
namespace {

namespace fs = std::filesystem;

void WriteDepth(const fs::path& path, float mm) {
  fs::create_directories(path.parent_path());
  ASSERT_TRUE(cv::imwrite(path.string(), cv::Mat(4, 4, CV_32F, cv::Scalar(mm))));
}

// A dataset merged from links to other datasets' sequences (scripts/merge_synth.py, as the
// shipped model's retraining data is): its ground truth is matched under the link's name. It
// used to be keyed by where the link leads ("../depthtrain/seq_052/0000"), so eval found none.
TEST(MatchDepthFiles, GroundTruthBehindFolderLinksIsMatchedByTheLinksName) {
  const fs::path dir = testing::ScratchDir("endoscale_eval_linked_truth");
  WriteDepth(dir / "original" / "seq_052" / "0000.depth.tiff", 50);
  fs::create_directories(dir / "merged");
  fs::create_directory_symlink(dir / "original" / "seq_052", dir / "merged" / "d1_seq_052");
  WriteDepth(dir / "pred" / "d1_seq_052" / "0000.depth.tiff", 40);
  WriteDepth(dir / "pred" / "d1_seq_053" / "0000.depth.tiff", 40);  // no truth: left out

  const std::vector<DepthPair> pairs =
      MatchDepthFiles((dir / "pred").string(), (dir / "merged").string());
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_EQ(pairs[0].key, "d1_seq_052/0000");
  EXPECT_EQ(fs::path(pairs[0].gt_depth), dir / "merged" / "d1_seq_052" / "0000.depth.tiff");
  EXPECT_NEAR(EvaluateDepth(pairs).metric.mean.abs_rel, 0.2, 1e-6);
}

}  // namespace
}  // namespace endoscale
