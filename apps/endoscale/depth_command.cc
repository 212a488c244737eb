#include <CLI/CLI.hpp>
#include <algorithm>
#include <cctype>
#include <filesystem>
#include <iostream>
#include <opencv2/imgcodecs.hpp>

#include "cli_vocabulary.h"
#include "commands.h"
#include "endoscale/core/errors.h"
#include "endoscale/depth/depth_estimator.h"
#include "endoscale/io/files.h"
#include "endoscale/io/npy.h"
#include "endoscale/io/output_folder.h"
#include "endoscale/run/frame_source.h"

namespace endoscale::app {
namespace {

namespace fs = std::filesystem;

struct DepthArgs {
  std::string input, weights, output;
  std::string size, fuse_size;
  std::string normalize = "monodepth2";
  std::string output_kind = "disparity";
  bool overwrite = false, recursive = false, calibrate_int8 = false;
  std::string model_output = "disparity";
  std::string format = "npy";
  std::string precision = "auto";
  std::string device = "cpu";
  std::string fusion_guide = "low";
  int threads = 0, fusion_radius = 8;
  double fusion_eps = 1e-3, min_depth = 0.1, max_depth = 100;
};

void WriteMap(const std::string& path, const cv::Mat& map) {
  const std::string ext = fs::path(path).extension().string();
  if (ext == ".npy") {
    WriteNpy(path, map);
  } else if (ext == ".tiff" || ext == ".tif") {
    WriteImageAtomic(path, map);  // float32 TIFF
  } else {
    throw InputError(path, "output must end in .npy or .tiff");
  }
}

// --size, else the model's training size (else 320x256).
cv::Size NetworkSize(const DepthArgs& a, cv::Size trained) {
  return a.size.empty() ? DefaultNetworkSize(trained) : ParseSize(a.size, "--size");
}

// --calibrate-int8: the fp32 encoder's activation ranges over the input's frames, at the
// network size (and the fusion size) the maps would be made at, written beside the weights.
int CalibrateInt8(const DepthArgs& a) {
  if (!fs::exists(a.input)) throw InputError(a.input, "file not found");
  const InputNormalization normalization = ParseInputNormalization(a.normalize, "--normalize");
  Int8Calibrator calibrator(a.weights, normalization, a.threads);
  std::vector<cv::Size> sizes = {NetworkSize(a, calibrator.TrainedSize())};
  if (!a.fuse_size.empty()) sizes.push_back(ParseSize(a.fuse_size, "--fuse-size"));
  FrameSource source(FrameSelection{a.input, 0, -1, 1, a.recursive});
  std::string stem, error, where;
  cv::Mat bgr;
  while (source.Next(stem, bgr, error, where)) {
    if (bgr.empty()) throw InputError(error);
    for (const cv::Size& size : sizes) calibrator.Add(bgr, size);
  }
  if (calibrator.frames() == 0) throw InputError(a.input, "holds no frame to calibrate on");
  const std::string path = calibrator.Write(a.overwrite);
  std::cerr << "wrote the int8 encoder's activation ranges over " << calibrator.frames()
            << " frame passes to " << path << "\n";
  return 0;
}

int RunDepth(const DepthArgs& a) {
  if (a.calibrate_int8) return CalibrateInt8(a);
  if (a.output.empty()) throw OptionError("--output", "is required (unless --calibrate-int8)");
  RelativeDepthOptions model_options;
  model_options.normalization = ParseInputNormalization(a.normalize, "--normalize");
  model_options.model_output = ParseRelativeDepthKind(a.model_output, "--model-output");
  model_options.threads = a.threads;
  model_options.device = a.device;
  model_options.precision = ParseInferencePrecision(a.precision, "--precision", a.device);

  DepthEstimatorOptions options;
  if (!a.fuse_size.empty()) options.fuse_size = ParseSize(a.fuse_size, "--fuse-size");
  options.output_kind = ParseRelativeDepthKind(a.output_kind, "--output-kind");
  options.min_depth = a.min_depth;
  options.max_depth = a.max_depth;
  options.fusion.radius = a.fusion_radius;
  options.fusion.eps = a.fusion_eps;
  options.fusion.guide =
      a.fusion_guide == "high" ? FusionGuide::kHighGuidesLow : FusionGuide::kLowGuidesHigh;

  // The same frames `run` would take from the input (a folder's masks and outputs skipped).
  if (!fs::exists(a.input)) throw InputError(a.input, "file not found");
  // A folder or a video gives many maps: the output is then a folder.
  const bool folder = fs::is_directory(a.input) || !HasImageExtension(a.input);
  FrameSource source(FrameSelection{a.input, 0, -1, 1, a.recursive});
  if (folder) {
    PrepareOutputFolder(a.output, "depth", {a.input, a.weights}, a.overwrite);
  } else {
    const std::string ext = fs::path(a.output).extension().string();
    if (ext != ".npy" && ext != ".tiff" && ext != ".tif") {
      throw InputError(a.output,
                       "output must end in .npy or .tiff (or be a folder, for a folder "
                       "of images)");
    }
    CheckOutputIsNotAnInput(a.output, {a.input, a.weights});
  }

  const auto model = LoadRelativeDepthModel(a.weights, model_options);  // loaded once
  options.size = NetworkSize(a, model->TrainedSize());
  options.Check();
  std::cerr << model->Describe() << ", input " << options.size.width << "x" << options.size.height;
  if (options.fuse_size.area() > 0) {
    std::cerr << " fused with " << options.fuse_size.width << "x" << options.fuse_size.height;
  }
  std::cerr << "\n";

  double total_network_ms = 0, total_fusion_ms = 0;
  int written = 0;
  std::string stem, error, where;
  cv::Mat bgr;
  while (source.Next(stem, bgr, error, where)) {
    if (bgr.empty()) throw InputError(error);
    const DepthEstimate estimate = EstimateRelativeDepth(*model, bgr, options);
    total_network_ms += estimate.network_ms;
    total_fusion_ms += estimate.fusion_ms;
    const std::string out =
        folder ? (fs::path(a.output) / (stem + "." + a.format)).string() : a.output;
    if (folder) fs::create_directories(fs::path(out).parent_path());  // --recursive: subfolders
    WriteMap(out, estimate.values);
    ++written;
  }
  const double n = std::max(1, written);
  std::cerr << "wrote " << written << " " << a.output_kind << " map(s) to " << a.output
            << "; network " << total_network_ms / n << " ms/frame";
  if (options.fuse_size.area() > 0) std::cerr << ", fusion " << total_fusion_ms / n << " ms/frame";
  std::cerr << "\n";
  return 0;
}

}  // namespace

Command DepthCommand() {
  return {
      "depth", "relative depth (disparity or depth) of images with a Monodepth2-type network",
      [](CLI::App& sub) -> std::function<int()> {
        auto a = std::make_shared<DepthArgs>();
        sub.add_option("--input", a->input, "an image, a folder of images or a video")->required();
        sub.add_option("--weights", a->weights,
                       "Monodepth2 folder (encoder.pth + depth.pth), TorchScript .pt or .onnx")
            ->required();
        sub.add_option("--output", a->output,
                       "OUT.npy / OUT.tiff, or a folder for a folder or a video (required "
                       "unless --calibrate-int8)");
        sub.add_flag("--calibrate-int8", a->calibrate_int8,
                     "instead of maps, record the fp32 encoder's activation ranges over the "
                     "input's frames at --size (and --fuse-size) and write them beside a "
                     "Monodepth2 folder's weights (int8_ranges.json), for --precision int8; "
                     "--overwrite replaces them");
        sub.add_option("--size", a->size,
                       "network input WxH, multiples of 32 (default: the encoder's training "
                       "size, else 320x256)");
        sub.add_option("--fuse-size", a->fuse_size,
                       "second, high-resolution pass WxH fused by the guided filter "
                       "(the paper: 480x384)");
        sub.add_option("--normalize", a->normalize, "input normalisation")
            ->check(CLI::IsMember({"monodepth2", "none"}))
            ->capture_default_str();
        sub.add_option("--output-kind", a->output_kind, "what to write")
            ->check(CLI::IsMember({"disparity", "depth"}))
            ->capture_default_str();
        sub.add_option("--model-output", a->model_output, "what a TorchScript / ONNX model outputs")
            ->check(CLI::IsMember({"disparity", "depth"}));
        sub.add_flag("--recursive", a->recursive,
                     "a folder's subfolders too (outputs mirror them)");
        sub.add_flag("--overwrite", a->overwrite,
                     "write into a non-empty output folder that depth did not write");
        sub.add_option("--format", a->format, "file type in an output folder")
            ->check(CLI::IsMember({"npy", "tiff"}));
        sub.add_option("--min-depth", a->min_depth, "disparity-to-depth range (Monodepth2's units)")
            ->capture_default_str();
        sub.add_option("--max-depth", a->max_depth, "(AF-SfMLearner uses 150)")
            ->capture_default_str();
        sub.add_option("--threads", a->threads, "intra-op threads, 0 = all cores");
        sub.add_option(
               "--precision", a->precision,
               "auto (bf16 on CPUs with AVX512-BF16 or AMX, else fp32), fp32 (reproducible), bf16, "
               "int8 (a Monodepth2 folder's encoder, from its int8_ranges.json)")
            ->check(CLI::IsMember({"auto", "fp32", "bf16", "int8"}));
        sub.add_option("--device", a->device, "cpu, cuda, cuda:N");
        sub.add_option("--fusion-radius", a->fusion_radius, "guided filter radius (px)");
        sub.add_option("--fusion-eps", a->fusion_eps, "guided filter eps (relative)");
        sub.add_option("--fusion-guide", a->fusion_guide,
                       "low: the low-res pass guides (the paper); high: the opposite")
            ->check(CLI::IsMember({"low", "high"}));
        return [a] { return RunDepth(*a); };
      }};
}

}  // namespace endoscale::app
