#include "endoscale/eval/dataset_benchmark.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "endoscale/core/errors.h"
#include "endoscale/core/machine.h"
#include "endoscale/core/scratch_dir_for_tests.h"
#include "endoscale/core/threads.h"
#include "endoscale/eval/report.h"
#include "endoscale/segmentation/segmenter.h"
#include "endoscale/synth/synth_dataset.h"

namespace endoscale {
namespace {

namespace fs = std::filesystem;

fs::path Fresh(const std::string& name) {
  const std::string test = ::testing::UnitTest::GetInstance()->current_test_info()->name();
  return ::endoscale::testing::ScratchDir("endoscale_dataset_benchmark_" + test + "_" + name);
}

int CountLines(const fs::path& p) {
  std::ifstream in(p);
  int n = 0;
  for (std::string line; std::getline(in, line);) ++n;
  return n;
}

// A rendered dataset whose test sequence comes with an ideal relative depth (the true inverse
// depth, as a perfect network would give up to scale), so that what the variants change is
// measured without a trained model.
struct Fixture {
  fs::path data, relative;
  std::string test_sequence;
};

Fixture MakeFixture() {
  Fixture f;
  f.data = Fresh("data");
  SynthDatasetOptions o;
  o.out_dir = f.data.string();
  o.sequences = 3;
  o.frames = 2;
  o.seed = 3;
  o.sequence.width = 320;
  o.sequence.height = 256;
  o.sequence.min_instruments = o.sequence.max_instruments = 1;
  o.sequence.smoke_probability = 0;
  o.render.threads = 1;
  const SynthDatasetSummary s = WriteSynthDataset(o);
  f.test_sequence = s.test.at(0);
  f.relative = Fresh("relative");
  for (const std::string& stem : SequenceFrameStems((f.data / f.test_sequence).string())) {
    const cv::Mat z = cv::imread((f.data / f.test_sequence / (stem + ".depth.tiff")).string(),
                                 cv::IMREAD_UNCHANGED);
    cv::Mat disparity = cv::Mat::zeros(z.size(), CV_32F);
    for (int v = 0; v < z.rows; ++v)
      for (int u = 0; u < z.cols; ++u)
        if (z.at<float>(v, u) > 0) disparity.at<float>(v, u) = 1 / z.at<float>(v, u);
    cv::imwrite((f.relative / (stem + ".tiff")).string(), disparity);
  }
  return f;
}

TEST(DatasetBenchmark, RunsTheVariantsAndWritesTheThreeTables) {
  const Fixture f = MakeFixture();
  RunOptions base;
  base.relative_depth = f.relative.string();
  base.relative_kind = RelativeDepthKind::kDisparity;
  const std::vector<PipelineVariant> variants = PaperVariants(base, /*dataset_has_masks=*/true);
  // The lite U-Net row comes with the shipped segmenter (in the source tree's models/).
  const size_t expected = ShippedSegmenterWeights().empty() ? 8 : 9;
  ASSERT_EQ(variants.size(), expected);
  EXPECT_EQ(variants[0].run.depth.fuse_size, cv::Size(480, 384));
  EXPECT_EQ(variants[3].run.frame.fit.estimator, ScaleEstimator::kLeastSquares);
  EXPECT_EQ(variants[4].run.tracker.time_constant_frames, 0);
  EXPECT_EQ(variants[0].run.frame.fit.model, ScaleModel::kScale);
  EXPECT_EQ(variants[5].name, "affine_model");
  EXPECT_EQ(variants[5].run.frame.fit.model, ScaleModel::kAffine);

  DatasetBenchmarkOptions o;
  o.dataset_dir = f.data.string();
  o.out_dir = Fresh("out").string();
  std::ostringstream log;
  const DatasetBenchmark b = RunDatasetBenchmark(o, variants, log);
  EXPECT_EQ(b.layout, DatasetLayout::kSynth);
  ASSERT_EQ(b.sequences, std::vector<std::string>{f.test_sequence});
  ASSERT_EQ(b.variants.size(), expected);
  EXPECT_EQ(b.variants.back().variant.name, "true_masks_low");
  const VariantResult& oracle = b.variants[b.variants.size() - 2];
  EXPECT_EQ(oracle.variant.name, "true_masks");
  EXPECT_EQ(oracle.frames, 2);
  // Ideal relative depth and true labels: the median-scaled depth is near exact, the recovered
  // scale within the geometry's error.
  EXPECT_LT(oracle.overall.median_scaled.mean.abs_rel, 0.05);
  EXPECT_LT(oracle.overall.metric.mean.abs_rel, 0.15);
  ASSERT_EQ(oracle.sequences.size(), 1u);

  WriteTables(b, o.out_dir);
  const fs::path out(o.out_dir);
  EXPECT_EQ(CountLines(out / "table1.csv"), static_cast<int>(expected) + 1);  // + header
  EXPECT_EQ(CountLines(out / "table2.csv"), 3);  // header + the sequence + all
  EXPECT_EQ(CountLines(out / "table3.csv"), 4);  // header + low, 640, 480
  EXPECT_NE(Table3Markdown(b).find("320x256 + 640x512 fused"), std::string::npos);
  EXPECT_TRUE(fs::exists(out / "tables.json"));
  EXPECT_TRUE(fs::exists(out / "tables.md"));
  // The times name what they were measured on: the CPU, the threads, the precision.
  const nlohmann::json tables = nlohmann::json::parse(std::ifstream(out / "tables.json"));
  EXPECT_EQ(tables.at("cpu"), CpuModelName());
  EXPECT_EQ(tables.at("variants").at(0).at("precision"), "fp32");
  EXPECT_EQ(tables.at("variants").at(0).at("threads"), ResolveThreadCount(0));
  std::ifstream all_tables(out / "tables.md");
  const std::string all((std::istreambuf_iterator<char>(all_tables)), {});
  EXPECT_NE(all.find("Table 3: fusion resolutions and the presets; ms/frame is the frame loop's "
                     "wall clock on " +
                     CpuModelName()),
            std::string::npos)
      << all;
  EXPECT_NE(Table3Markdown(b).find("--preset paper"), std::string::npos);
  EXPECT_NE(Table3Markdown(b).find("--preset fast"), std::string::npos);

  // The report of one variant: three figures, images, the summary numbers.
  const std::string page =
      WriteReport(MatchDepthFiles((out / "true_masks").string(), f.data.string()), oracle.overall,
                  (out / "report").string());
  std::ifstream in(page);
  std::stringstream html;
  html << in.rdbuf();
  const std::string text = html.str();
  size_t figures = 0;
  for (size_t p = text.find("<svg class=\"figure\""); p != std::string::npos;
       p = text.find("<svg class=\"figure\"", p + 1))
    ++figures;
  EXPECT_EQ(figures, 3u);
  EXPECT_NE(text.find("data:image/png;base64,"), std::string::npos);
  EXPECT_NE(text.find("data-figures-ok"), std::string::npos);
  EXPECT_EQ(text.find("http://"), text.find("http://www.w3.org/2000/svg"));  // no network
}

TEST(DatasetBenchmark, BadOptionsNameTheField) {
  DatasetBenchmarkOptions o;
  EXPECT_THROW(o.Check(), InputError);
  o.dataset_dir = "d";
  o.out_dir = "o";
  o.layout = "kitti";
  EXPECT_THROW(o.Check(), InputError);
  o.layout = "auto";
  o.max_depth_mm = 0;
  EXPECT_THROW(o.Check(), InputError);
}

}  // namespace
}  // namespace endoscale
