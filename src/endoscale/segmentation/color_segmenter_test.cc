#include "endoscale/segmentation/color_segmenter.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

// Drawn views (640x512) of what real frames show and the rendered ones do not: full-frame
// views, black shafts in shadow at the border, dark organs, grey shafts on orange tissue.
constexpr int kWidth = 640, kHeight = 512;

// Tissue of the given BGR colour, shaded smoothly (brighter in the middle, as under an
// endoscope's light) with sensor noise. Seeded.
cv::Mat Tissue(const cv::Scalar& bgr, uint64_t seed) {
  cv::Mat image(kHeight, kWidth, CV_8UC3);
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0, 3);
  for (int v = 0; v < kHeight; ++v) {
    for (int u = 0; u < kWidth; ++u) {
      const double r2 =
          std::pow((u - kWidth / 2.0) / kWidth, 2) + std::pow((v - kHeight / 2.0) / kHeight, 2);
      const double light = 1.0 - 0.6 * r2 + 0.05 * std::sin(u / 17.0) * std::cos(v / 23.0);
      for (int c = 0; c < 3; ++c) {
        image.at<cv::Vec3b>(v, u)[c] = cv::saturate_cast<uint8_t>(bgr[c] * light + noise(rng));
      }
    }
  }
  return image;
}

enum class Shading {
  kFrontLit,  // lit along its middle, dark at both rims (the light beside the camera)
  kSideLit,   // lit along one rim, falling to dark at the other (a shaft in a shadow's edge)
};

// A shaft from `from` (on or past the border) to `to`, `width` px wide, shaded across its
// width from `dark_bgr` to `lit_bgr`. Draws it into `image` and `truth` (255).
void DrawShaft(cv::Mat& image, cv::Mat& truth, cv::Point2d from, cv::Point2d to, double width,
               const cv::Scalar& dark_bgr, const cv::Scalar& lit_bgr,
               Shading shading = Shading::kFrontLit) {
  const cv::Point2d d = (to - from) / cv::norm(to - from);
  const cv::Point2d n(-d.y, d.x);
  for (int v = 0; v < image.rows; ++v) {
    for (int u = 0; u < image.cols; ++u) {
      const cv::Point2d p = cv::Point2d(u, v) - from;
      const double along = p.dot(d), across = p.dot(n);
      if (along < 0 || along > cv::norm(to - from) || std::abs(across) > width / 2) continue;
      const double lit = shading == Shading::kFrontLit
                             ? std::sqrt(std::max(0.0, 1 - std::pow(2 * across / width, 2)))
                             : 0.5 + across / width;
      for (int c = 0; c < 3; ++c) {
        image.at<cv::Vec3b>(v, u)[c] =
            cv::saturate_cast<uint8_t>(dark_bgr[c] + lit * (lit_bgr[c] - dark_bgr[c]));
      }
      truth.at<uint8_t>(v, u) = 255;
    }
  }
}

// A white highlight along the middle of the shaft DrawShaft drew from `from` to `to`, over the
// first `fraction` of its length and `width` px wide (the light beside the camera on metal).
// Returns its pixels.
cv::Mat DrawHighlightAlongShaft(cv::Mat& image, const cv::Mat& truth, cv::Point2d from,
                                cv::Point2d to, double fraction, int width,
                                const cv::Scalar& white_bgr) {
  cv::Mat highlight = cv::Mat::zeros(image.size(), CV_8U);
  cv::line(highlight, from, from + fraction * (to - from), cv::Scalar(255), width);
  highlight &= truth;
  image.setTo(white_bgr, highlight);
  return highlight;
}

double Iou(const cv::Mat& a, const cv::Mat& b) {
  return cv::countNonZero(a & b) / static_cast<double>(cv::countNonZero(a | b));
}

TEST(ColorSegmenter, FullFrameBlackShaftInShadowAtTheBorder) {
  // No field stop: a third of the black shaft lies in shadow below the unlit level, touching
  // the border, and must not be taken for the frame around a lens's image circle.
  cv::Mat image = Tissue(cv::Scalar(70, 110, 200), 1);
  cv::Mat truth = cv::Mat::zeros(image.size(), CV_8U);
  DrawShaft(image, truth, {700, 80}, {330, 260}, 90, cv::Scalar(3, 3, 4), cv::Scalar(40, 40, 44),
            Shading::kSideLit);
  const cv::Mat mask = SegmentInstrumentsByColor(image);
  EXPECT_GT(Iou(mask, truth), 0.9);
}

TEST(ColorSegmenter, DarkRedOrganBesideAShaftIsTissue) {
  // A dark liver lobe (dark, but clearly red) beside a black shaft: the shaft is found, the
  // organ is not.
  cv::Mat image = Tissue(cv::Scalar(80, 120, 210), 2);
  cv::ellipse(image, cv::Point(200, 380), cv::Size(170, 110), 20, 0, 360, cv::Scalar(14, 16, 48),
              cv::FILLED);
  cv::Mat organ = cv::Mat::zeros(image.size(), CV_8U);
  cv::ellipse(organ, cv::Point(200, 380), cv::Size(170, 110), 20, 0, 360, cv::Scalar(255),
              cv::FILLED);
  cv::Mat truth = cv::Mat::zeros(image.size(), CV_8U);
  DrawShaft(image, truth, {-40, 120}, {360, 250}, 70, cv::Scalar(10, 10, 12),
            cv::Scalar(45, 45, 50));
  const cv::Mat mask = SegmentInstrumentsByColor(image);
  EXPECT_GT(Iou(mask, truth), 0.9);
  const cv::Mat organ_alone = organ & ~truth;
  EXPECT_LT(cv::countNonZero(mask & organ_alone), 0.02 * cv::countNonZero(organ_alone));
}

TEST(ColorSegmenter, GreyShaftOnOrangeTissue) {
  cv::Mat image = Tissue(cv::Scalar(60, 130, 220), 3);
  cv::Mat truth = cv::Mat::zeros(image.size(), CV_8U);
  DrawShaft(image, truth, {680, 330}, {250, 290}, 100, cv::Scalar(70, 72, 78),
            cv::Scalar(170, 172, 178));
  EXPECT_GT(Iou(SegmentInstrumentsByColor(image), truth), 0.9);
}

TEST(ColorSegmenter, AFieldStopAndItsVignettingAreBackground) {
  // A circular image with dark, vignetted tissue along its rim and a grey shaft entering
  // through the rim: the frame outside and the unlit rim are not instruments, the shaft is.
  cv::Mat image = Tissue(cv::Scalar(70, 110, 200), 4);
  cv::Mat truth = cv::Mat::zeros(image.size(), CV_8U);
  DrawShaft(image, truth, {660, 260}, {300, 230}, 80, cv::Scalar(80, 80, 85),
            cv::Scalar(170, 170, 176));
  cv::Mat circle = cv::Mat::zeros(image.size(), CV_8U);
  cv::circle(circle, cv::Point(320, 256), 250, cv::Scalar(255), cv::FILLED);
  cv::Mat rim = cv::Mat::zeros(image.size(), CV_8U);
  cv::circle(rim, cv::Point(320, 256), 250, cv::Scalar(255), 24);
  image.setTo(cv::Scalar(6, 6, 10), rim & ~truth & circle);  // unlit tissue at the rim
  image.setTo(cv::Scalar(0, 0, 0), circle == 0);
  truth &= circle;
  const cv::Mat mask = SegmentInstrumentsByColor(image);
  EXPECT_EQ(cv::countNonZero(mask & (circle == 0)), 0);
  EXPECT_GT(Iou(mask, truth), 0.9);
  // Taken as a full-frame view, the unlit rim is kept as dark tool pixels: the field stop is
  // what tells them apart.
  ColorSegmenterOptions full_frame;
  full_frame.field_stop.enabled = false;
  EXPECT_LT(Iou(SegmentInstrumentsByColor(image, full_frame), truth), 0.5);
}

TEST(ColorSegmenter, AHighlightAlongAShaftToTheBorderIsToolAndOneOnTissueIsNot) {
  // The light beside the camera makes a white stripe along a metal shaft's middle; here it
  // runs to the image border, 16 px wide (wider than the closing's disc), so that neither the
  // closing nor hole filling reaches it. Left out, it splits the mask lengthwise into two thin
  // shafts. A highlight on the tissue beside it stays background.
  cv::Mat image = Tissue(cv::Scalar(80, 110, 205), 6);
  cv::Mat truth = cv::Mat::zeros(image.size(), CV_8U);
  const cv::Point2d from(-20, 300), to(420, 250);
  DrawShaft(image, truth, from, to, 76, cv::Scalar(60, 60, 64), cv::Scalar(165, 165, 170));
  const cv::Mat stripe =
      DrawHighlightAlongShaft(image, truth, from, to, 0.75, 16, cv::Scalar(248, 249, 250));
  cv::Mat tissue_highlight = cv::Mat::zeros(image.size(), CV_8U);
  cv::ellipse(tissue_highlight, cv::Point(520, 110), cv::Size(40, 12), 30, 0, 360, cv::Scalar(255),
              cv::FILLED);
  image.setTo(cv::Scalar(245, 247, 250), tissue_highlight);

  const cv::Mat mask = SegmentInstrumentsByColor(image);
  EXPECT_GT(Iou(mask, truth), 0.95);
  EXPECT_GT(cv::countNonZero(mask & stripe), 0.99 * cv::countNonZero(stripe));
  EXPECT_EQ(cv::countNonZero(mask & tissue_highlight), 0);
  cv::Mat labels;
  EXPECT_EQ(cv::connectedComponents(mask, labels, 8), 2);  // background and one shaft
}

TEST(ColorSegmenter, ASpeckledHighlightRunningToTheFieldStopIsTool) {
  // A letterboxed view (black bars at the sides, as EndoVis 2017's frames) and a metal shaft
  // entering through the left bar. Its highlight is a band 40 px wide, wider than the closing's
  // disc, speckled with grey pixels (textured metal: a fifth of the band, in clusters smaller
  // than the opening's disc), and it runs to the field stop. The speckles, removed by the
  // opening, and the bar, outside the view, are neither tissue around the highlight: it is tool.
  cv::Mat image = Tissue(cv::Scalar(80, 110, 205), 7);
  cv::Mat truth = cv::Mat::zeros(image.size(), CV_8U);
  const cv::Point2d from(-20, 330), to(430, 240);
  DrawShaft(image, truth, from, to, 110, cv::Scalar(60, 60, 64), cv::Scalar(160, 160, 166));
  cv::Mat band =
      DrawHighlightAlongShaft(image, truth, from, to, 0.6, 40, cv::Scalar(246, 248, 250));
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<int> u_of(0, kWidth - 1), v_of(0, kHeight - 1);
  for (int placed = 0; placed < 250;) {
    const cv::Point p(u_of(rng), v_of(rng));
    if (band.at<uint8_t>(p) == 0) continue;
    cv::circle(image, p, 1, cv::Scalar(150, 150, 155),
               cv::FILLED);  // 3x3: the opening's disc is 5x5
    ++placed;
  }
  cv::Mat view = cv::Mat::zeros(image.size(), CV_8U);
  view(cv::Rect(80, 0, kWidth - 160, kHeight)).setTo(255);
  image.setTo(cv::Scalar(0, 0, 0), view == 0);
  truth &= view;
  band &= view;

  const cv::Mat mask = SegmentInstrumentsByColor(image);
  EXPECT_GT(cv::countNonZero(mask & band), 0.97 * cv::countNonZero(band));
  EXPECT_GT(Iou(mask, truth), 0.95);
  EXPECT_EQ(cv::countNonZero(mask & (view == 0)), 0);
}

TEST(ColorSegmenter, BadOptionsAndImagesAreInputErrors) {
  ColorSegmenterOptions options;
  options.dark_min_red_ratio = 1;
  EXPECT_THROW(SegmentInstrumentsByColor(Tissue(cv::Scalar(70, 110, 200), 5), options), InputError);
  options = {};
  options.field_stop.min_convexity = 0;
  EXPECT_THROW(options.Check(), InputError);
  options = {};
  options.highlight_min_tool_fraction = 0;
  EXPECT_THROW(options.Check(), InputError);
  EXPECT_THROW(SegmentInstrumentsByColor(cv::Mat(4, 4, CV_8U)), InputError);
}

}  // namespace
}  // namespace endoscale
