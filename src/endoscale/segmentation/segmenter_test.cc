#include "endoscale/segmentation/segmenter.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "endoscale/core/errors.h"
#include "endoscale/io/npy.h"
#include "endoscale/segmentation/color_segmenter.h"
#include "endoscale/synth/analytic_scene.h"

namespace endoscale {
namespace {

// Written by the CTest fixture perception_make_unet11_fixture (python3-torch), run first.
std::string Fixture(const std::string& name) {
  return std::string(ENDOSCALE_UNET11_FIXTURE) + "/" + name;
}

struct Case {
  std::string head, format;
  int classes;
};

void PrintTo(const Case& c, std::ostream* os) { *os << c.head << " " << c.format; }

class Unet11Parity : public ::testing::TestWithParam<Case> {};

TEST_P(Unet11Parity, ScoresMatchPyTorch) {
  SegmenterOptions options;
  options.name = "unet11";
  options.head = ParseSegmentationHead(GetParam().head);
  options.weights = Fixture("unet11_" + GetParam().head + "_" + GetParam().format + ".pt");
  const auto segmenter = MakeSegmenter(options);
  const cv::Mat image = cv::imread(Fixture("image.png"), cv::IMREAD_COLOR);
  const Segmentation seg = segmenter->Segment(image);
  const NpyArray expected = ReadNpy(Fixture("scores_" + GetParam().head + ".npy"));
  ASSERT_EQ(expected.shape, (std::vector<int64_t>{GetParam().classes, 256, 320}));
  ASSERT_EQ(seg.scores.channels(), GetParam().classes);
  // Relative to the scores' spread, as the issue asks.
  double lo = 1e30, hi = -1e30, max_diff = 0;
  for (int c = 0; c < GetParam().classes; ++c) {
    for (int v = 0; v < 256; ++v) {
      for (int u = 0; u < 320; ++u) {
        const double e = expected.data[(static_cast<size_t>(c) * 256 + v) * 320 + u];
        const double got = seg.scores.ptr<float>(v)[u * GetParam().classes + c];
        lo = std::min(lo, e);
        hi = std::max(hi, e);
        max_diff = std::max(max_diff, std::abs(got - e));
      }
    }
  }
  EXPECT_LT(max_diff / (hi - lo), 1e-4) << max_diff << " over a spread of " << hi - lo;
  EXPECT_EQ(seg.labels.size(), image.size());
}

INSTANTIATE_TEST_SUITE_P(HeadsAndFormats, Unet11Parity,
                         ::testing::Values(Case{"parts", "zip", 4}, Case{"parts", "legacy", 4},
                                           Case{"binary", "zip", 1}, Case{"instruments", "zip", 8}),
                         [](const auto& info) {
                           return info.param.head + "_" + info.param.format;
                         });

TEST(Segmenter, HeadMismatchAndBadOptionsAreInputErrors) {
  SegmenterOptions options;
  options.name = "unet11";
  options.head = SegmentationHead::kBinary;
  options.weights = Fixture("unet11_parts_zip.pt");
  EXPECT_THROW(MakeSegmenter(options), InputError);
  options.weights = "/nonexistent.pt";
  EXPECT_THROW(MakeSegmenter(options), InputError);
  options.name = "sam";
  EXPECT_THROW(MakeSegmenter(options), InputError);
  EXPECT_THROW(ParseSegmentationHead("tools"), InputError);
}

TEST(ColorSegmenter, FindsTheInstrumentsOfSyntheticFrames) {
  RandomSceneOptions scene_options;
  scene_options.num_instruments = 2;
  RenderOptions render;
  render.supersampling = 2;
  render.noise_std = 2;
  for (uint64_t seed : {1000003ULL, 1000004ULL, 1000005ULL}) {
    const AnalyticScene scene = RandomAnalyticScene(scene_options, seed);
    const RenderedFrame frame = RenderAnalyticScene(scene, render);
    const cv::Mat pred = MakeSegmenter({})->Segment(frame.image).labels;
    const cv::Mat truth = frame.labels > 0;
    const double iou = cv::countNonZero(pred & truth) / double(cv::countNonZero(pred | truth));
    EXPECT_GT(iou, 0.9) << "seed " << seed;
  }
}

TEST(ColorSegmenter, ReddishTissueAloneIsNoInstrument) {
  AnalyticScene scene;  // tissue only
  const RenderedFrame frame = RenderAnalyticScene(scene, {});
  EXPECT_EQ(cv::countNonZero(SegmentInstrumentsByColor(frame.image)), 0);
}

}  // namespace
}  // namespace endoscale
