#pragma once

#include <Eigen/Core>
#include <array>
#include <opencv2/core/mat.hpp>
#include <optional>
#include <string>
#include <vector>

#include "endoscale/core/camera.h"
#include "endoscale/core/status.h"
#include "endoscale/geometry/axis_uncertainty.h"
#include "endoscale/geometry/cylinder.h"
#include "endoscale/perception/edge_refine.h"
#include "endoscale/perception/field_stop.h"
#include "endoscale/perception/shaft_edges.h"
#include "endoscale/pose/finish_change_tip.h"
#include "endoscale/record/frame_record.h"  // TipSource, EdgeSource

namespace endoscale {

// What the reported uncertainty (InstrumentPose::uncertainty) adds to the edges' pixel scatter,
// so that it covers the errors masks really have (bench/pose_uncertainty_coverage):
// - a mask's boundary errors are correlated along it: the edge fit's variances count
//   n_eff = max(2, extent / edge_correlation_px) independent points instead of its n inliers,
//   with a per-point sigma of at least min_edge_sigma_px;
// - the tip's position along the axis: tip_sigma_px of the tip source, in pixels along the
//   projected axis, converted to mm there and added to the tip's covariance along the axis.
// Defaults chosen on bench/pose_uncertainty_coverage --seed=1 (rendered scenes, lite U-Net;
// docs/results.md), checked on --seed=2; tip_sigma_rim_px raised from 4 to 8 on seeds 2 and 3
// (their good poses' tips were 87-90 % covered at 4), checked on seed 4.
struct PoseUncertaintyOptions {
  double edge_correlation_px = 60;
  double min_edge_sigma_px = 0.5;
  double tip_sigma_rim_px = 8;            // label masks: the shaft / wrist boundary
  double tip_sigma_finish_change_px = 4;  // binary mask and image
  double tip_sigma_edge_end_px = 10;      // binary mask alone: the clevis keeps the radius
  // A binary mask's straight edges run on past the shaft's end over the wrist, up to a length
  // L (mm): on the da Vinci PSM 9.1 mm from the shaft's end to the pitch joint (SurRoL's
  // tool_roll_link mesh, synth/psm_meshes.h), whose first 5 mm keep the shaft's radius, and a
  // further 9.1 mm to the yaw joint (psm.urdf), where the jaws start to splay: 18.2 mm. Without
  // a change of finish to place it, the tip lies anywhere over it: uniform on [0, L] behind the
  // edges' end, whose second moment about that end is L^2 / 3, added along the axis. Measured
  // on the renderer's colour masks (bench/pose_uncertainty_coverage --color-only): edge-end
  // tips 6-12 mm distal of the truth; at 9.1 mm (to the pitch joint) seeds 1 and 4 still had
  // edge-end tips 11-12 mm off, so the length runs to the yaw joint (seeds 2, 3, 5-7 check it,
  // docs/results.md). 0: not added.
  double edge_end_run_on_mm = 18.2;
  // A change of finish the image shows may be the shaft's end or, where shaft and collar share
  // one finish, the collar's distal end: the first 5 mm of the clevis keep the shaft's radius
  // (the same mesh). The shaft's end then lies anywhere over [0, L] proximal of the change, whose
  // second moment about it is L^2 / 3, added along the axis. Measured on the renderer's colour
  // masks: finish-change tips either within 1 mm or 3-6 mm distal of the truth (docs/results.md,
  // "A change of finish may be the collar's"). 0: not added.
  double finish_change_collar_mm = 5;
  void Check() const;  // throws InputError naming the field
};

// When an edge refined on the image replaces the mask's (ChooseEdgeSource). The image's edge is
// taken only where it carries evidence the mask lacks: seen along most of the edge, tighter
// than the mask's boundary, and away from the mask's line by more than a pixel-exact mask's
// quantisation. A rendered or hand-labelled mask is already on the edge to within that (its
// image is sampled at the same pixel centres), and the image's shading and noise can only pull
// it off; a segmenter's soft, offset boundary is what the image corrects.
struct EdgeChoiceOptions {
  // Fraction of the samples along the edge that show the edge's contrast.
  double min_image_coverage = 0.6;
  // The image's line must leave the mask's by more than this, at one end of the edge at least:
  // about the RMS of a pixel-exact mask's boundary points about its line (0.2-0.3 px). Chosen
  // on rendered sequences (bench/rendered_pose_table): at 0.5 the lite U-Net's soft masks kept
  // too many of their own edges (median angle 0.46 deg, against 0.36 at 0.25).
  double min_disagreement_px = 0.25;
  void Check() const;  // throws InputError naming the field
};

// The evidence one edge's choice was made on (the image's fields are 0 when refinement failed).
struct EdgeEvidence {
  EdgeSource source = EdgeSource::kMask;
  double image_coverage = 0;   // samples with contrast, over the samples along the edge
  double disagreement_px = 0;  // the image line's largest distance from the mask's, at the ends
  double image_rms_px = 0;     // the refined points' residual
  bool image_refined = false;  // refinement gave a line
};

struct InstrumentPoseOptions {
  double radius_mm = 4.5;
  int min_shaft_area_px = 150;
  int max_instruments = 3;
  // An instrument whose axis direction is this uncertain (1 sigma, from the edges' scatter as
  // if independent, before PoseUncertaintyOptions) is reported as degenerate.
  double max_direction_std_deg = 5;
  PoseUncertaintyOptions uncertainty;
  // Binary masks: the straight part of an edge ends at the first gap this long (pixels, along
  // the edge) between its inlier points, walking from the proximal end.
  double max_edge_gap_px = 4;
  // Binary masks: once the tip is placed, the edges are fitted again on the points this far
  // (mm, along the axis) or more behind it, off the clevis and wrist (0: not).
  double binary_refit_margin_mm = 2;
  // ...and behind a tip at the straight edges' end (TipSource::kEdgeEnd), this far: there the
  // edges may have run on over the clevis, whose silhouette is not the shaft's (9.1 mm from the
  // shaft's end to the pitch joint on the PSM, SurRoL's tool_roll_link mesh). Chosen against 2
  // and 18.2 mm on seeds 1 and 6 of bench/pose_uncertainty_coverage, checked on 2-5 and 7
  // (docs/results.md, "Edges that end on the clevis"). binary_refit_margin_mm 0 turns both off.
  double edge_end_refit_margin_mm = 9.1;
  FinishChangeOptions finish;
  BinarySplit binary_split = BinarySplit::kByThickParts;  // touching tools in binary masks
  // A solved instrument is refused (degenerate) when less than this fraction of its cylinder's
  // image behind the tip lies on tool pixels of the mask: edges fitted on two different tools,
  // or on a shadow, give an axis whose silhouette covers tissue (SilhouetteFill). With an image,
  // pixels outside its field stop (found with `field_stop`) do not count: a shaft entering
  // through a lens's image circle runs on, unseen, over the dark frame.
  double min_silhouette_fill = 0.8;
  FieldStopOptions field_stop;
  ShaftEdgeOptions edges;
  EdgeRefineOptions refine;
  EdgeChoiceOptions edge_choice;
  AxisFromEdgesOptions axis;
  void Check() const;  // throws InputError naming the field
};

// Which line an edge keeps: the image's when `refined` is set and passes every test of
// EdgeChoiceOptions against the mask's line `mask` (both in ideal pixels, over the mask line's
// extent sampled every `sample_step_px`), else the mask's.
EdgeEvidence ChooseEdgeSource(const LineFit& mask, const LineFit* refined, double sample_step_px,
                              const EdgeChoiceOptions& options);

// One instrument's pose, camera frame, mm. The axis direction points from the tip back along
// the shaft; axis.point is the axis point closest to the camera centre.
struct InstrumentPose {
  int id = 0;
  Status status = Status::kOk;
  std::string reason;
  bool axis_solved = false;  // axis, edges and uncertainty below are set
  CylinderAxis axis;
  std::optional<Eigen::Vector3d> tip_cam;
  std::optional<Eigen::Vector2d> tip_px;  // distorted pixel of the tip
  TipSource tip_source = TipSource::kNone;
  // Axial coordinate (mm, from axis.point along axis.direction) from which on, towards the
  // border, the mask's pixels lie on the cylinder: the tip's, except on a binary mask whose tip
  // the change of finish placed, where it is the straight edges' end (the da Vinci clevis' collar
  // has the shaft's radius, and its pixels are good scale samples). Unset without a tip.
  std::optional<double> cylinder_end_axial_mm;
  // A label rim that the image does not confirm (CheckRimFinish): the distance (mm, along the
  // axis towards the tip) to the change of finish the image shows distal of it, where the shaft
  // may end instead. The tip stays at the rim; its uncertainty along the axis covers both.
  std::optional<double> tip_alternative_distal_mm;
  std::array<Eigen::Vector3d, 2> edges_ideal_px{};  // undistorted pixel lines, unit (a, b)
  std::array<double, 2> edge_rms_px{};
  std::array<int, 2> edge_inliers{};
  bool refined_on_image = false;                // at least one edge is the image's
  std::array<EdgeEvidence, 2> edge_evidence{};  // set when an image was given
  AxisUncertainty uncertainty;
  // The axial coordinate (mm, along axis.direction from axis.point) of the point whose
  // covariance uncertainty.covariance holds: the tip's, or 0 without one.
  double uncertainty_axial_mm = 0;
  std::optional<double> silhouette_fill;  // SilhouetteFill, for solved axes
  // Set by the scale stage, not by the solver (run/metric_depth.h RefuseInconsistentShafts):
  // the depth network's change of log depth along the shaft minus the pose's
  // (ShaftDepthProfile::disagreement). Unset where it was not compared.
  std::optional<double> shaft_depth_disagreement;
};

struct PoseEstimate {
  Status status = Status::kNoTool;  // ok if any instrument is ok
  std::string reason;
  std::vector<InstrumentPose> instruments;
  // The instruments' masks (cropped to their boxes), one per entry of `instruments`: what
  // later stages sample the shaft's pixels from.
  std::vector<InstrumentMask> masks;
};

// Pose of every instrument in a mask (docs/DESIGN.md labels or binary, at the calibration's size):
// split into instruments (SplitInstruments), fit the two shaft edges, solve the axis in closed
// form, orient it by the distal end, place the tip (TipSource), and propagate the edges'
// scatter to an uncertainty. With a non-empty `image` (BGR or grey, same size) each edge is
// refined on the image gradient and keeps the refined line where the evidence says it is
// better (ChooseEdgeSource), and a binary mask's tip is moved to the shaft's change of
// finish where the image shows one (FinishChangeOptions), unless its edges step in (either
// mask edge's fit left a second, parallel structure out: LineFit::scale_held), where the
// straight part ends at a change of radius and the tip stays at the edges' end.
// Frame status: "no_tool" if the mask has no instrument, "degenerate" if none could be
// solved, "ok" otherwise (individual instruments may still be degenerate, with a reason).
// What the lens sees, where a solved cylinder's silhouette is checked against the mask
// (min_silhouette_fill): `field_stop` (CV_8U, 255 seen) when given, as the segmenter of `image`
// found it (Segmentation::field_stop), so that it is not looked for twice; otherwise the field
// stop found on a BGR `image` with options.field_stop, or the whole image.
// Throws InputError when the mask, image or field stop size differs from the calibration's, or
// the field stop is not CV_8U.
PoseEstimate EstimateInstrumentPoses(const cv::Mat& mask, const Camera& camera,
                                     const cv::Mat& image = cv::Mat(),
                                     const InstrumentPoseOptions& options = {},
                                     const cv::Mat& field_stop = cv::Mat());

// The pixels that show the shafts of the solved instruments (status ok), as a CV_8U 255 / 0
// image of the camera's size: with part labels, the shaft label's pixels; with a binary mask,
// the instrument's pixels behind the tip (on the shaft's side of its axial coordinate: where
// the ray meets the cylinder, or, for rays just outside it, where it passes the axis nearest):
// the straight part the binary solver found. For comparing with a shaft label (segmentation
// quality) and for overlays.
cv::Mat ShaftPixels(const PoseEstimate& estimate, const Camera& camera);

// The solver for one instrument, for callers that split the mask themselves.
InstrumentPose EstimateInstrumentPose(const InstrumentMask& instrument, const Camera& camera,
                                      const cv::Mat& gray, const InstrumentPoseOptions& options);

}  // namespace endoscale
