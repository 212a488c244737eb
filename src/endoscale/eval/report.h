#pragma once

// A self-contained HTML report of a depth evaluation (no network, no script library, no Python):
// the summary metrics, SVG figures written here (histograms of the per-frame Abs Rel and of
// the per-pixel relative error, the median-scaling ratio over time per sequence) and, for a
// selection of frames, the image, the ground truth and predicted depth, the error map and the
// run's overlay as embedded PNGs. A small inline script marks the page once every figure has
// laid out and every image decoded (body data-figures-ok), which the browser test reads.

#include <string>
#include <vector>

#include "endoscale/eval/depth_evaluation.h"

namespace endoscale {

struct ReportOptions {
  std::string title = "endoscale depth evaluation";
  int gallery_frames = 8;           // frames shown as images, evenly spread over the pairs
  int gallery_width = 256;          // pixels per image in the gallery
  double max_depth_mm = 150;        // as in the evaluation
  double max_relative_error = 0.5;  // the error map's and histogram's upper end
  bool overwrite = false;           // write into a non-empty folder eval did not write
  // three.js, inlined for the 3D view (Debian's libjs-three); without it the page says so.
  std::string three_js = "/usr/share/javascript/three/three.min.js";
  void Check() const;  // throws InputError naming the field
};

// Writes `dir`/report.html for `pairs` (eval/depth_evaluation.h), with `evaluation` as its
// summary. Images come from beside the ground truth (<key>.png) and overlays from beside the
// predictions (<key>.overlay.png), when they exist. Returns the path of the page. Throws
// InputError for unreadable depth files or an unwritable directory.
std::string WriteReport(const std::vector<DepthPair>& pairs, const DepthEvaluation& evaluation,
                        const std::string& dir, const ReportOptions& options = {});

}  // namespace endoscale
