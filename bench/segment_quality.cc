// IoU of the colour segmenter (or, with --lite, the lite U-Net) against reference masks: a
// development tool for images that cannot ship with the project (the EndoVis sample), and a
// check on synthetic ones.
//
//   build/bench/segment_quality IMAGE MASK [MASK ...] [--out PRED.png] [--focal PX]
//                               [--lite WEIGHTS [--bf16]]
//   (mask pixels > 0 are instrument; several masks are united; 10/20/30 EndoVis part values
//    give the shaft too, the pixels equal to 10: its recall by the instrument mask, and the
//    IoU of the shaft the binary pose solver finds on the mask with the image (ShaftPixels),
//    for a pinhole camera of focal length --focal (default: the image height) centred on the
//    image, since the sample frame has no calibration; with --lite, the solver gets the
//    network's part labels)
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "endoscale/pose/instrument_pose.h"
#include "endoscale/segmentation/color_segmenter.h"
#include "endoscale/segmentation/segmenter.h"

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: segment_quality IMAGE MASK [MASK ...] [--out PRED.png]\n");
    return 2;
  }
  const cv::Mat image = cv::imread(argv[1], cv::IMREAD_COLOR);
  cv::Mat truth, shaft;
  std::string out;
  double focal = image.rows;
  std::string lite;
  bool bf16 = false;
  for (int i = 2; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--lite") && i + 1 < argc) {
      lite = argv[++i];
      continue;
    }
    if (!std::strcmp(argv[i], "--bf16")) {
      bf16 = true;
      continue;
    }
    if (!std::strcmp(argv[i], "--out") && i + 1 < argc) {
      out = argv[++i];
      continue;
    }
    if (!std::strcmp(argv[i], "--focal") && i + 1 < argc) {
      focal = std::atof(argv[++i]);
      continue;
    }
    const cv::Mat m = cv::imread(argv[i], cv::IMREAD_GRAYSCALE);
    truth = truth.empty() ? (m > 0) : (truth | (m > 0));
    shaft = shaft.empty() ? (m == 10) : (shaft | (m == 10));
  }
  cv::Mat pred, labels;
  if (lite.empty()) {
    pred = endoscale::SegmentInstrumentsByColor(image);
    labels = pred / 255;
  } else {
    endoscale::SegmenterOptions options;
    options.name = "lite";
    options.weights = lite;
    options.bfloat16 = bf16;
    labels = endoscale::MakeSegmenter(options)->Segment(image).labels;
    pred = labels > 0;
  }
  const auto iou = [](const cv::Mat& a, const cv::Mat& b) {
    const double inter = cv::countNonZero(a & b), uni = cv::countNonZero(a | b);
    return uni > 0 ? inter / uni : 1.0;
  };
  std::printf("instrument IoU %.3f (predicted %d px, true %d px)", iou(pred, truth),
              cv::countNonZero(pred), cv::countNonZero(truth));
  if (cv::countNonZero(shaft) > 0) {
    std::printf("; shaft recall %.3f",
                cv::countNonZero(pred & shaft) / double(cv::countNonZero(shaft)));
    using namespace endoscale;
    const Camera camera(CameraParams{image.cols,
                                     image.rows,
                                     focal,
                                     focal,
                                     (image.cols - 1) / 2.0,
                                     (image.rows - 1) / 2.0,
                                     DistortionModel::kNone,
                                     {}});
    const PoseEstimate poses = EstimateInstrumentPoses(labels, camera, image);
    const cv::Mat solved_shaft = ShaftPixels(poses, camera);
    std::printf("; shaft IoU of the binary solver's shaft %.3f (%zu instruments, %s)",
                iou(solved_shaft, shaft), poses.instruments.size(),
                std::string(ToString(poses.status)).c_str());
    for (const InstrumentPose& p : poses.instruments) {  // what became of each candidate
      std::printf("\n  instrument %d: %s, silhouette fill %s, edges from %s / %s%s%s", p.id,
                  std::string(ToString(p.status)).c_str(),
                  p.silhouette_fill ? std::to_string(*p.silhouette_fill).c_str() : "-",
                  ToString(p.edge_evidence[0].source), ToString(p.edge_evidence[1].source),
                  p.reason.empty() ? "" : ": ", p.reason.c_str());
    }
  }
  std::printf("\n");
  if (!out.empty()) cv::imwrite(out, pred);
  return 0;
}
