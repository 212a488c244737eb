// The pose accuracy table on the Embree renderer's sequences (RunRenderedPoseProtocol): pose
// from the true label masks (alone and with the edges refined on the image), from the true
// tool / not-tool masks, and from the colour
// segmenter's masks with the edges refined on the image, without and with lens distortion.
//
//   build/bench/rendered_pose_table [--sequences=N] [--frames=N] [--lite=WEIGHTS]
//                                   [--binary-only] [--max-edge-gap=PX] [--no-finish]
//                                   [--no-binary-split] [--min-silhouette-fill=F]
//                                   [--binary-refit=MM] [--edge-end-refit=MM]
// With --lite, also from the lite U-Net's part labels (edges refined on the image).
// --binary-only: only the rows with tool / not-tool masks (true binary, with and without the
// image, and the colour segmenter's). --max-edge-gap: InstrumentPoseOptions::max_edge_gap_px,
// where a binary mask's straight edges are taken to end (a large value: at their last inlier).
// --no-finish: binary masks' tips from the edges alone, not from the image's change of finish.
// --no-binary-split: touching tools in binary masks left as one region.
// --min-disagreement=PX, --min-coverage=F: EdgeChoiceOptions (when the image's edge replaces
// the mask's). --binary-refit=MM: InstrumentPoseOptions::binary_refit_margin_mm (0: no refit);
// --edge-end-refit=MM: its edge_end_refit_margin_mm (behind a tip at the straight edges' end).
// --lite-only: only the lite U-Net's rows (with --lite), mask alone and with the image.
// --min-silhouette-fill: InstrumentPoseOptions::min_silhouette_fill (0: no such check).
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <opencv2/core.hpp>

#include "endoscale/eval/pose_protocol.h"

int main(int argc, char** argv) {
  using namespace endoscale;
  cv::setNumThreads(1);
  RenderedPoseProtocolOptions base;
  bool binary_only = false, lite_only = false;
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--sequences=", 12) == 0)
      base.num_sequences = std::atoi(argv[i] + 12);
    if (std::strncmp(argv[i], "--frames=", 9) == 0)
      base.frames_per_sequence = std::atoi(argv[i] + 9);
    if (std::strcmp(argv[i], "--binary-only") == 0) binary_only = true;
    if (std::strcmp(argv[i], "--no-finish") == 0) base.pose.finish.enabled = false;
    if (std::strncmp(argv[i], "--min-silhouette-fill=", 22) == 0)
      base.pose.min_silhouette_fill = std::atof(argv[i] + 22);
    if (std::strcmp(argv[i], "--no-binary-split") == 0) base.pose.binary_split = BinarySplit::kNone;
    if (std::strncmp(argv[i], "--min-disagreement=", 19) == 0)
      base.pose.edge_choice.min_disagreement_px = std::atof(argv[i] + 19);
    if (std::strncmp(argv[i], "--min-coverage=", 15) == 0)
      base.pose.edge_choice.min_image_coverage = std::atof(argv[i] + 15);
    if (std::strncmp(argv[i], "--binary-refit=", 15) == 0)
      base.pose.binary_refit_margin_mm = std::atof(argv[i] + 15);
    if (std::strncmp(argv[i], "--edge-end-refit=", 17) == 0)
      base.pose.edge_end_refit_margin_mm = std::atof(argv[i] + 17);
    if (std::strcmp(argv[i], "--lite-only") == 0) lite_only = true;
    if (std::strncmp(argv[i], "--max-edge-gap=", 15) == 0)
      base.pose.max_edge_gap_px = std::atof(argv[i] + 15);
    if (std::strncmp(argv[i], "--lite=", 7) == 0) {
      base.segmenter.name = "lite";
      base.segmenter.weights = argv[i] + 7;
    }
  }
  std::vector<std::pair<std::string, PoseProtocolResult>> rows;
  for (bool distortion : {false, true}) {
    base.sequence.distortion = distortion ? SynthDistortion::kRandom : SynthDistortion::kNone;
    const std::string suffix = distortion ? " (distortion)" : "";
    RenderedPoseProtocolOptions o = base;
    if (lite_only) {
      o.masks = RenderedMaskSource::kSegmenter;
      rows.emplace_back("lite U-Net" + suffix, RunRenderedPoseProtocol(o));
      o.use_image = true;
      rows.emplace_back("lite U-Net + image" + suffix, RunRenderedPoseProtocol(o));
      continue;
    }
    if (!binary_only) {
      o.masks = RenderedMaskSource::kTrueLabels;
      rows.emplace_back("true labels" + suffix, RunRenderedPoseProtocol(o));
      o.use_image = true;
      rows.emplace_back("true labels + image" + suffix, RunRenderedPoseProtocol(o));
      o.use_image = false;
    }
    o.masks = RenderedMaskSource::kTrueBinary;
    rows.emplace_back("true binary" + suffix, RunRenderedPoseProtocol(o));
    o.use_image = true;
    rows.emplace_back("true binary + image" + suffix, RunRenderedPoseProtocol(o));
    o.masks = RenderedMaskSource::kColorSegmenter;
    rows.emplace_back("colour segmenter + image" + suffix, RunRenderedPoseProtocol(o));
    if (!binary_only && !base.segmenter.weights.empty()) {
      o.masks = RenderedMaskSource::kSegmenter;
      o.use_image = false;
      rows.emplace_back("lite U-Net" + suffix, RunRenderedPoseProtocol(o));
      o.use_image = true;
      rows.emplace_back("lite U-Net + image" + suffix, RunRenderedPoseProtocol(o));
    }
  }
  std::printf("%s", FormatPoseProtocolTable(rows).c_str());
  return 0;
}
