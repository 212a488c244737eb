#include <CLI/CLI.hpp>
#include <chrono>
#include <filesystem>
#include <iostream>
#include <memory>
#include <opencv2/imgcodecs.hpp>

#include "commands.h"
#include "endoscale/core/calibration_io.h"
#include "endoscale/core/errors.h"
#include "endoscale/core/timing.h"
#include "endoscale/io/files.h"
#include "endoscale/pose/instrument_pose.h"
#include "endoscale/pose/pose_record.h"
#include "endoscale/segmentation/segmenter.h"

namespace endoscale::app {

namespace {

struct PoseArgs {
  std::string mask_path;
  std::string camera_path;
  std::string image_path;
  std::string json_path;
  double radius_mm = 4.5;
  SegmenterOptions segmenter;
  std::string head = "parts";
  bool no_field_stop = false;
};

int RunPose(const PoseArgs& args) {
  InstrumentPoseOptions options;
  options.radius_mm = args.radius_mm;
  options.field_stop.enabled = !args.no_field_stop;
  options.Check();
  if (args.mask_path.empty() && args.image_path.empty()) {
    throw InputError("--mask", "give --mask, or --image to segment the frame first");
  }
  const Camera camera = LoadCamera(args.camera_path);
  cv::Mat image;
  if (!args.image_path.empty()) image = ReadImageFile(args.image_path, cv::IMREAD_COLOR);
  // The mask's and the image's sizes and content are checked by EstimateInstrumentPoses; its
  // messages get the file's name.
  cv::Mat mask;
  cv::Mat field_stop;  // the segmenter's, which the pose takes rather than look again
  if (args.mask_path.empty()) {
    // No mask: segment the image first; the edges of a predicted mask are then refined on the
    // image (its boundary is biased by the shading where tool meets tissue).
    SegmenterOptions segmenter = args.segmenter;
    segmenter.head = ParseSegmentationHead(args.head);
    segmenter.field_stop = options.field_stop;
    const Segmentation segmentation = MakeSegmenter(segmenter)->Segment(image);
    mask = PoseMask(segmentation);
    field_stop = segmentation.field_stop;
  } else {
    mask = ReadImageFile(args.mask_path, cv::IMREAD_UNCHANGED);
  }

  const auto start = std::chrono::steady_clock::now();
  const std::string frame_file = args.mask_path.empty() ? args.image_path : args.mask_path;
  PoseEstimate estimate;
  try {
    estimate = EstimateInstrumentPoses(mask, camera, image, options, field_stop);
  } catch (const OptionError&) {
    throw;
  } catch (const InputError& e) {
    throw InputError(frame_file, e.what());  // "x.png: mask: is 10x10, the calibration ..."
  }
  const double ms = MsSince(start);
  const std::string text = RecordText(PoseFrameRecord(
      std::filesystem::path(frame_file).filename().string(), estimate, {{"pose", ms}}));
  if (args.json_path.empty()) {
    std::cout << text;
  } else {
    WriteFileAtomic(args.json_path, text);
    std::cerr << "status " << ToString(estimate.status) << ", " << estimate.instruments.size()
              << " instrument(s); wrote " << args.json_path << "\n";
  }
  return 0;
}

}  // namespace

Command PoseCommand() {
  return {
      "pose",
      "3D pose of each instrument shaft from a label mask (and optionally the image); the "
      "record: docs/FORMATS.md",
      [](CLI::App& sub) {
        auto args = std::make_shared<PoseArgs>();
        sub.add_option("--mask", args->mask_path,
                       "label mask PNG (0 tissue, 1 shaft, 2 wrist, 3 jaws) or binary mask; "
                       "without it --image is segmented first");
        sub.add_option("--camera", args->camera_path,
                       "calibration (OpenCV YAML/JSON, SCARED stereo JSON, ROS camera_info)")
            ->required();
        sub.add_option("--radius-mm", args->radius_mm, "shaft radius in mm")->capture_default_str();
        sub.add_option("--image", args->image_path,
                       "the frame: refines each edge on its intensity gradient");
        sub.add_option("--json", args->json_path, "write the record here (default: stdout)");
        sub.add_option("--segmenter", args->segmenter.name,
                       "without --mask: color (default), lite, or a checkpoint of unet11, unet16, "
                       "albunet, linknet34")
            ->check(CLI::IsMember({"color", "unet11", "unet16", "albunet", "linknet34", "lite"}));
        sub.add_option("--seg-weights", args->segmenter.weights,
                       "the network's checkpoint / lite weights");
        sub.add_option("--head", args->head,
                       "the network's head: binary, parts (shaft, wrist, claspers), instruments (7 "
                       "types: taken as tool / not tool)")
            ->check(CLI::IsMember({"binary", "parts", "instruments"}))
            ->capture_default_str();
        sub.add_flag("--no-field-stop", args->no_field_stop,
                     "take the view as full-frame: do not look for the lens's field stop (else "
                     "the segmenter labels nothing outside it and the silhouette check counts "
                     "only what the lens sees), as run --no-field-stop");
        return [args] { return RunPose(*args); };
      }};
}

}  // namespace endoscale::app
