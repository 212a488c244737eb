// Does the pose's reported uncertainty cover its errors on video as endoscopes record it? The
// renderer's sequences (random blur, noise, smoke, lens distortion), their frames through no
// codec, JPEG at qualities 95 / 75 / 50 (what an MJPG video holds) and H.264 (FFmpeg's
// defaults), segmented by the lite U-Net (and the colour segmenter) with the edges refined on
// the image, then solved. Per row: the instruments solved (status ok, with a tip) and, of
// those, the fraction whose angle error lies within 2 reported sigmas (axis) and of the tip
// coordinates within 2 sigmas of their axis (tip), with the gross errors (over 5 deg or 5 mm)
// that were reported ok.
//
//   build/bench/pose_uncertainty_coverage [--sequences=N] [--frames=N] [--seed=S]
//                                         [--lite=WEIGHTS] [--color | --color-only]
//                                         [--edge-correlation=PX]
//                                         [--tip-rim=PX] [--tip-finish=PX] [--tip-edge-end=PX]
//                                         [--min-edge-sigma=PX] [--edge-end-run-on=MM]
//                                         [--finish-collar=MM] [--edge-end-refit=MM]
//                                         [--finish-search=MM]
//                                         [--features=CSV]
//                                         [--size=WxH] [--depth-model=WEIGHTS]
//                                         [--max-shaft-disagreement=LOG]
// --features writes one row per solved instrument (masks, codec, its errors and uncertainty, and
// the evidence the solver had: silhouette fill, edge residuals and inliers, the image's contrast
// along each edge and its disagreement with the mask, the tip's source; tip_axial_err_mm is the
// tip's error along the estimated axis, positive towards the shaft's entry), to study which
// evidence tells a gross error. With --depth-model, each frame's relative depth is predicted,
// the poses it contradicts are refused as `run` refuses them (--max-shaft-disagreement, `run`'s
// default; 0: measured, not refused), and the CSV gets each shaft's change of log depth from its
// near to its far half, as the pose and as the network see it (CompareShaftDepthProfile; empty
// when too few samples).
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <opencv2/core.hpp>
#include <string>

#include "endoscale/eval/pose_protocol.h"
#include "endoscale/segmentation/segmenter.h"

int main(int argc, char** argv) {
  using namespace endoscale;
  cv::setNumThreads(2);
  RenderedPoseProtocolOptions base;
  base.num_sequences = 8;
  base.frames_per_sequence = 4;
  base.sequence.distortion = SynthDistortion::kRandom;
  base.use_image = true;
  base.segmenter.name = "lite";
  base.segmenter.weights = ShippedSegmenterWeights();
  bool color = false, color_only = false;
  std::string features_path;
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--sequences=", 12) == 0)
      base.num_sequences = std::atoi(argv[i] + 12);
    if (std::strncmp(argv[i], "--frames=", 9) == 0)
      base.frames_per_sequence = std::atoi(argv[i] + 9);
    if (std::strncmp(argv[i], "--seed=", 7) == 0)
      base.seed = std::strtoull(argv[i] + 7, nullptr, 10);
    if (std::strncmp(argv[i], "--lite=", 7) == 0) base.segmenter.weights = argv[i] + 7;
    if (std::strcmp(argv[i], "--color") == 0) color = true;
    if (std::strcmp(argv[i], "--color-only") == 0) color = color_only = true;
    if (std::strncmp(argv[i], "--features=", 11) == 0) features_path = argv[i] + 11;
    if (std::strncmp(argv[i], "--depth-model=", 14) == 0) base.depth_model = argv[i] + 14;
    if (std::strncmp(argv[i], "--max-shaft-disagreement=", 25) == 0)
      base.shaft_check.max_log_disagreement = std::atof(argv[i] + 25);
    if (std::strncmp(argv[i], "--size=", 7) == 0) {
      std::sscanf(argv[i] + 7, "%dx%d", &base.sequence.width, &base.sequence.height);
    }
    // PoseUncertaintyOptions, to calibrate them: --edge-correlation=PX --tip-rim=PX
    // --tip-finish=PX --tip-edge-end=PX --min-edge-sigma=PX --edge-end-run-on=MM
    PoseUncertaintyOptions& u = base.pose.uncertainty;
    if (std::strncmp(argv[i], "--edge-correlation=", 19) == 0)
      u.edge_correlation_px = std::atof(argv[i] + 19);
    if (std::strncmp(argv[i], "--tip-rim=", 10) == 0) u.tip_sigma_rim_px = std::atof(argv[i] + 10);
    if (std::strncmp(argv[i], "--tip-finish=", 13) == 0)
      u.tip_sigma_finish_change_px = std::atof(argv[i] + 13);
    if (std::strncmp(argv[i], "--tip-edge-end=", 15) == 0)
      u.tip_sigma_edge_end_px = std::atof(argv[i] + 15);
    if (std::strncmp(argv[i], "--min-edge-sigma=", 17) == 0)
      u.min_edge_sigma_px = std::atof(argv[i] + 17);
    if (std::strncmp(argv[i], "--edge-end-run-on=", 18) == 0)
      u.edge_end_run_on_mm = std::atof(argv[i] + 18);
    if (std::strncmp(argv[i], "--finish-collar=", 16) == 0)
      u.finish_change_collar_mm = std::atof(argv[i] + 16);
    if (std::strncmp(argv[i], "--edge-end-refit=", 17) == 0)
      base.pose.edge_end_refit_margin_mm = std::atof(argv[i] + 17);
    if (std::strncmp(argv[i], "--finish-search=", 16) == 0)
      base.pose.finish.search_mm = std::atof(argv[i] + 16);
  }
  std::printf(
      "| masks | frames through | solved | axis within 2 sigma | tip within 2 sigma | "
      "median angle (deg) | median abs tip (mm) | gross errors reported ok |\n"
      "|---|---|---:|---:|---:|---:|---:|---:|\n");
  struct Codec {
    const char* name;
    FrameCodec codec;
    int quality;
  };
  const Codec codecs[] = {{"no codec", FrameCodec::kNone, 0},
                          {"JPEG 95", FrameCodec::kJpeg, 95},
                          {"JPEG 75", FrameCodec::kJpeg, 75},
                          {"JPEG 50", FrameCodec::kJpeg, 50},
                          {"H.264", FrameCodec::kH264, 0}};
  FILE* features = features_path.empty() ? nullptr : std::fopen(features_path.c_str(), "w");
  if (features) {
    std::fprintf(
        features,
        "masks,codec,angle_deg,tip_err_mm,direction_std_deg,tip_std_max_mm,tip_z_mm,"
        "fill,rms0,rms1,inliers0,inliers1,coverage0,coverage1,disagree0,disagree1,"
        "image_edges,tip_source,angular_width_deg,tip_dx,tip_dy,tip_dz,tip_std_x,tip_std_y,"
        "tip_std_z,tip_alternative_distal_mm,tip_axial_err_mm,tip_behind_edge_end_mm,"
        "pose_log_change,network_log_change\n");
  }
  std::vector<std::pair<const char*, RenderedMaskSource>> sources = {
      {"lite U-Net", RenderedMaskSource::kSegmenter}};
  if (color_only) sources.clear();
  if (color) sources.emplace_back("colour segmenter", RenderedMaskSource::kColorSegmenter);
  for (const auto& [source_name, source] : sources) {
    for (const Codec& c : codecs) {
      RenderedPoseProtocolOptions o = base;
      o.masks = source;
      o.codec = c.codec;
      if (c.quality > 0) o.jpeg_quality = c.quality;
      const PoseProtocolResult r = RunRenderedPoseProtocol(o);
      int gross = 0;
      for (const PoseErrors& e : r.errors) gross += e.angle_deg > 5 || e.tip_abs_mm.maxCoeff() > 5;
      for (size_t k = 0; features && k < r.poses.size(); ++k) {
        const InstrumentPose& p = r.poses[k];
        const PoseErrors& e = r.errors[k];
        int image_edges = 0;
        for (const EdgeEvidence& ev : p.edge_evidence)
          image_edges += ev.source == EdgeSource::kImage;
        std::fprintf(
            features,
            "%s,%s,%.4f,%.4f,%.4f,%.4f,%.2f,%.4f,%.4f,%.4f,%d,%d,%.4f,%.4f,%.4f,%.4f,%d,"
            "%s,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%s,%.4f,%.4f,",
            source_name, c.name, e.angle_deg, e.tip_abs_mm.norm(), p.uncertainty.direction_std_deg,
            p.uncertainty.point_std_mm.maxCoeff(), p.tip_cam->z(), p.silhouette_fill.value_or(-1),
            p.edge_rms_px[0], p.edge_rms_px[1], p.edge_inliers[0], p.edge_inliers[1],
            p.edge_evidence[0].image_coverage, p.edge_evidence[1].image_coverage,
            p.edge_evidence[0].disagreement_px, p.edge_evidence[1].disagreement_px, image_edges,
            std::string(ToString(p.tip_source)).c_str(), p.uncertainty.angular_width_deg,
            e.tip_abs_mm.x(), e.tip_abs_mm.y(), e.tip_abs_mm.z(), p.uncertainty.point_std_mm.x(),
            p.uncertainty.point_std_mm.y(), p.uncertainty.point_std_mm.z(),
            p.tip_alternative_distal_mm ? std::to_string(*p.tip_alternative_distal_mm).c_str() : "",
            (*p.tip_cam - r.true_tips_mm[k]).dot(p.axis.direction),
            (*p.tip_cam - p.axis.point).dot(p.axis.direction) -
                p.cylinder_end_axial_mm.value_or(std::nan("")));
        const bool profiled = k < r.shaft_profiles.size() && r.shaft_profiles[k].has_value();
        if (profiled) {
          std::fprintf(features, "%.4f,%.4f\n", r.shaft_profiles[k]->pose_log_change,
                       r.shaft_profiles[k]->network_log_change);
        } else {
          std::fprintf(features, ",\n");
        }
      }
      std::printf("| %s | %s | %d/%d | %.0f %% | %.0f %% | %.2f | %.2f / %.2f / %.2f | %d |\n",
                  source_name, c.name, r.solved, r.scenes, 100 * r.AxisCoverage(2),
                  100 * r.TipCoverage(2), r.median_angle_deg, r.median_tip_abs_mm.x(),
                  r.median_tip_abs_mm.y(), r.median_tip_abs_mm.z(), gross);
      std::fflush(stdout);
    }
  }
  if (features) std::fclose(features);
  return 0;
}
