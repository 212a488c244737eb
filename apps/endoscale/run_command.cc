#include <CLI/CLI.hpp>
#include <iostream>

#include "cli_vocabulary.h"
#include "commands.h"
#include "endoscale/core/errors.h"
#include "endoscale/depth/depth_estimator.h"
#include "endoscale/run/run_pipeline.h"

namespace endoscale::app {
namespace {

struct RunArgs {
  RunOptions options;
  std::string relative_kind = "disparity";
  std::string size, fuse_size, normalize = "monodepth2", precision = "auto", head = "parts";
  std::string scale_model = "scale", preset = "fast";
  bool verbose = false, quiet = false, no_field_stop = false;
};

int RunRun(RunArgs& a) {
  RunOptions& o = a.options;
  o.segmenter.head = ParseSegmentationHead(a.head);
  o.relative_kind = ParseRelativeDepthKind(a.relative_kind, "--relative-kind");
  o.frame.fit.model = ParseScaleModel(a.scale_model, "--scale-model");
  ApplyPreset(a.preset, a.size, a.fuse_size);
  if (!a.size.empty()) o.depth.size = ParseSize(a.size, "--size");
  if (!a.fuse_size.empty()) o.depth.fuse_size = ParseSize(a.fuse_size, "--fuse-size");
  o.model.normalization = ParseInputNormalization(a.normalize, "--normalize");
  o.model.precision = ResolvePrecision(a.precision, "--precision", o);
  o.verbosity = a.quiet ? Verbosity::kQuiet : a.verbose ? Verbosity::kVerbose : Verbosity::kNormal;
  o.field_stop.enabled = !a.no_field_stop;
  const RunSummary s = RunPipeline(o, std::cerr);
  if (!a.quiet) {
    std::cerr << s.rows.size() << " frame(s): " << s.frames_with_scale << " with their own scale, "
              << s.frames_carried << " carried, " << s.frames_without_scale << " without scale, "
              << s.frames_failed << " failed; outputs and summary.json / summary.csv in "
              << o.output_dir << "\n";
    for (const auto& [stage, ms] : s.mean_stage_ms) {
      std::cerr << "  " << stage << ": " << ms << " ms/frame\n";
    }
    std::cerr << "  field stop: " << s.field_stop << "\n";
    if (!s.skipped_files.empty()) {
      std::cerr << "  not frames, skipped:";
      const char* separator = " ";
      for (const auto& [reason, count] : s.skipped_files) {
        std::cerr << separator << count << " " << reason;
        separator = ", ";
      }
      std::cerr << "\n";
    }
  }
  return s.frames_failed > 0 ? 1 : 0;
}

}  // namespace

Command RunCommand() {
  return {
      "run",
      "metric depth (mm) for an image, a folder of images or a video (outputs and how to load "
      "them: docs/FORMATS.md)",
      [](CLI::App& sub) -> std::function<int()> {
        auto a = std::make_shared<RunArgs>();
        RunOptions& o = a->options;
        sub.add_option("--input", o.input, "IMAGE, DIR or VIDEO")->required();
        sub.add_option("--camera", o.camera_path, "calibration (OpenCV YAML/JSON, ROS)")
            ->required();
        sub.add_option("--output", o.output_dir, "output folder")->required();
        sub.add_option("--radius-mm", o.frame.pose.radius_mm, "instrument shaft radius, mm (> 0)")
            ->capture_default_str();
        sub.add_option("--mask", o.mask,
                       "instrument masks: FILE, or DIR with <stem>.png / "
                       "<stem>.mask.png (else each frame is segmented)");
        sub.add_option("--relative-depth", o.relative_depth,
                       "relative maps from any network: FILE or DIR with <stem>.tiff / .npy "
                       "/ 16-bit .png");
        sub.add_option("--relative-kind", a->relative_kind, "what those maps hold")
            ->check(CLI::IsMember({"disparity", "depth"}))
            ->capture_default_str();
        sub.add_option("--weights", o.weights,
                       "built-in network (as `depth --weights`), when no --relative-depth");
        sub.add_option("--segmenter", o.segmenter.name,
                       "without --mask: color (default), lite, or a checkpoint of unet11, unet16, "
                       "albunet, linknet34 (robot-surgery-segmentation / TernausNet)")
            ->check(CLI::IsMember({"color", "unet11", "unet16", "albunet", "linknet34", "lite"}));
        sub.add_option("--seg-weights", o.segmenter.weights,
                       "the network's checkpoint / lite weights");
        sub.add_option("--head", a->head,
                       "the network's head: binary, parts (shaft, wrist, claspers), instruments "
                       "(7 types: taken as tool / not tool)")
            ->check(CLI::IsMember({"binary", "parts", "instruments"}))
            ->capture_default_str();
        sub.add_option("--preset", a->preset, kPresetHelp)
            ->check(CLI::IsMember({"fast", "paper"}))
            ->capture_default_str();
        sub.add_option("--size", a->size, "network input WxH, multiples of 32 (default 320x256)");
        sub.add_option("--fuse-size", a->fuse_size,
                       "high-resolution pass WxH fused in (default none; the paper: 480x384); "
                       "the scale is fitted on the --size pass and carried to the fused map "
                       "through the scene (frame_fit.reference_ratio, docs/FORMATS.md)");
        sub.add_option("--normalize", a->normalize, "network input normalisation")
            ->check(CLI::IsMember({"monodepth2", "none"}))
            ->capture_default_str();
        sub.add_option(
               "--precision", a->precision,
               "auto (bf16 on CPUs with AVX512-BF16 or AMX, else fp32; fp32 with --scale-model "
               "affine), fp32 (reproducible), bf16, "
               "int8 (a Monodepth2 folder's encoder, from its int8_ranges.json: endoscale depth "
               "--calibrate-int8); --segmenter lite runs in bf16 with a bf16 depth network")
            ->check(CLI::IsMember({"auto", "fp32", "bf16", "int8"}))
            ->capture_default_str();
        sub.add_option("--threads", o.model.threads, "network threads, 0 = all cores")
            ->capture_default_str();
        sub.add_option("--device", o.model.device, "cpu, cuda, cuda:N")->capture_default_str();
        sub.add_option("--scale-model", a->scale_model,
                       "scale: D = eta f(z), for scale-consistent networks (Monodepth2 and its "
                       "kind, the shipped model); affine: D = eta f(z) + gamma, for "
                       "affine-invariant maps (MiDaS, Depth Anything)")
            ->check(CLI::IsMember({"scale", "affine"}))
            ->capture_default_str();
        sub.add_option("--scale-time-constant", o.tracker.time_constant_frames,
                       "Kalman filter of the log scale over frames: a frame of nominal "
                       "uncertainty moves it by 1 - exp(-1/T); 0: each frame its own (for "
                       "networks whose scale is not consistent over frames)")
            ->check(CLI::NonNegativeNumber)
            ->capture_default_str();
        sub.add_option("--map-log-std", o.tracker.map_log_std,
                       "the depth network's own scale error between the tools and the scene "
                       "beside them, log, 1 sigma: added to the scale's reported log_std (the "
                       "default is the shipped model's on rendered video; give your network's; "
                       "0: none)")
            ->check(CLI::NonNegativeNumber)
            ->capture_default_str();
        sub.add_option("--max-shaft-disagreement", o.frame.shaft_check.max_log_disagreement,
                       "refuse a pose (status inconsistent) whose shaft recedes from its near "
                       "half to its far half by more than this (log depth) beyond what the depth "
                       "network sees; 0: no check (docs/results.md)")
            ->check(CLI::NonNegativeNumber)
            ->capture_default_str();
        sub.add_flag("--no-field-stop", a->no_field_stop,
                     "take the view as full-frame: do not look for the lens's field stop (else "
                     "pixels outside it, found on the first frame, get no depth, and the "
                     "segmenter and the pose leave out those outside each frame's)");
        sub.add_flag("--refine-edges", o.refine_edges_on_image,
                     "refine the shaft edges on the image gradient (always, for segmented masks)");
        sub.add_option("--start", o.start, "first frame index (>= 0)")->capture_default_str();
        sub.add_option("--end", o.end, "stop before this frame index (-1: the end)")
            ->capture_default_str();
        sub.add_option("--every", o.every, "every n-th frame (>= 1)")->capture_default_str();
        sub.add_flag("--recursive", o.recursive,
                     "a folder's subfolders too (each a sequence; outputs mirror them)");
        sub.add_flag("--ply", o.ply, "write <stem>.ply point clouds (mm, camera frame)");
        sub.add_option("--ply-stride", o.ply_stride, "every n-th pixel in the point cloud (>= 1)")
            ->capture_default_str();
        sub.add_option("--max-depth-mm", o.max_depth_mm, "depths beyond are unknown (0), mm")
            ->capture_default_str();
        sub.add_flag("--resume", o.resume, "skip frames whose outputs are complete");
        sub.add_flag("--overwrite", o.overwrite,
                     "write into a non-empty folder that run did not write (never into an "
                     "input folder)");
        sub.add_flag("--verbose", a->verbose, "a line per frame");
        sub.add_flag("--quiet", a->quiet, "errors only");
        return [a] { return RunRun(*a); };
      }};
}

}  // namespace endoscale::app
