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
#include "endoscale/perception/shaft_edges.h"

namespace endoscale {

// How the tip's position along the axis was found.
enum class TipSource {
  kRim,      // the visible rim of the shaft's distal end (label masks: shaft / wrist boundary)
  kEdgeEnd,  // where the straight silhouette edges end (binary masks)
  kNone,     // the distal end is out of view
};
std::string_view ToString(TipSource source);  // "rim", "edge_end", "none"

struct InstrumentPoseOptions {
  double radius_mm = 4.5;
  int min_shaft_area_px = 150;
  int max_instruments = 3;
  // An instrument whose axis direction is this uncertain (1 sigma, from the edges' scatter)
  // is reported as degenerate.
  double max_direction_std_deg = 5;
  ShaftEdgeOptions edges;
  EdgeRefineOptions refine;
  AxisFromEdgesOptions axis;
  void Check() const;  // throws InputError naming the field
};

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
  std::array<Eigen::Vector3d, 2> edges_ideal_px{};  // undistorted pixel lines, unit (a, b)
  std::array<double, 2> edge_rms_px{};
  std::array<int, 2> edge_inliers{};
  bool refined_on_image = false;
  AxisUncertainty uncertainty;
};

struct PoseEstimate {
  Status status = Status::kNoTool;  // ok if any instrument is ok
  std::string reason;
  std::vector<InstrumentPose> instruments;
  // The instruments' masks (cropped to their boxes), one per entry of `instruments`: what
  // later stages sample the shaft's pixels from.
  std::vector<InstrumentMask> masks;
};

// Pose of every instrument in a mask (DESIGN.md labels or binary, at the calibration's size):
// split into instruments, fit the two shaft edges, solve the axis in closed form, orient it by
// the distal end, place the tip, and propagate the edges' scatter to an uncertainty. With a
// non-empty `image` (BGR or grey, same size) each edge is refined on the image gradient.
// Frame status: "no_tool" if the mask has no instrument, "degenerate" if none could be
// solved, "ok" otherwise (individual instruments may still be degenerate, with a reason).
// Throws InputError when the mask or image size differs from the calibration's.
PoseEstimate EstimateInstrumentPoses(const cv::Mat& mask, const Camera& camera,
                                     const cv::Mat& image = cv::Mat(),
                                     const InstrumentPoseOptions& options = {});

// The solver for one instrument, for callers that split the mask themselves.
InstrumentPose EstimateInstrumentPose(const InstrumentMask& instrument, const Camera& camera,
                                      const cv::Mat& gray, const InstrumentPoseOptions& options);

}  // namespace endoscale
