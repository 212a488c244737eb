// A downstream program against the installed package: it includes a public header of every
// target (so that an installed header's includes resolve), solves a shaft axis from the forward
// model's edges, and links endoscale::run (and through it the networks).
#include <cstdio>
#include <string>

#include "endoscale/checkpoint/checkpoint.h"
#include "endoscale/core/camera.h"
#include "endoscale/core/errors.h"
#include "endoscale/datasets/dataset_readers.h"
#include "endoscale/datasets/synth_layout.h"
#include "endoscale/depth/relative_depth.h"
#include "endoscale/eval/depth_evaluation.h"
#include "endoscale/geometry/cylinder.h"
#include "endoscale/io/output_folder.h"
#include "endoscale/metrics/depth_metrics.h"
#include "endoscale/perception/instrument_mask.h"
#include "endoscale/pose/instrument_pose.h"
#include "endoscale/record/frame_record.h"
#include "endoscale/run/run_pipeline.h"
#include "endoscale/segmentation/segmenter.h"
#include "endoscale/synth/analytic_scene.h"
#include "endoscale/train/losses.h"

int main() {
  const auto axis = endoscale::CylinderAxis::Through({10, -5, 80}, {1, 0.2, -0.5}, 4.5);
  const auto normals = endoscale::EdgeNormalsFromAxis(axis);
  if (!normals) return 1;
  const auto solved = endoscale::AxisFromEdgeNormals((*normals)[0], (*normals)[1], 4.5);
  if (!solved) return 1;
  const double error = (solved->point - axis.point).norm();
  // The run's options validate themselves in the installed library too.
  endoscale::RunOptions options;
  bool refused = false;
  try {
    options.Check();
  } catch (const endoscale::InputError&) {
    refused = true;
  }
  // The record writes its schema's keys.
  endoscale::FrameRecord record;
  record.frame = "000000";
  const bool written =
      endoscale::RecordText(record).find("\"frame\": \"000000\"") != std::string::npos;
  std::printf("axis point error %.3g mm; empty run options refused: %s; record written: %s\n",
              error, refused ? "yes" : "no", written ? "yes" : "no");
  return error < 1e-9 && refused && written ? 0 : 1;
}
