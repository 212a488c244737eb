#pragma once

// Relative depth networks behind one interface: Monodepth2 (official checkpoint files, read
// without Python), any TorchScript module, and ONNX through OpenCV DNN. Light header: no
// LibTorch include.

#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

namespace endoscale {

enum class InputNormalization {
  kMonodepth2,  // (x - 0.45) / 0.225 inside the encoder: the official weights expect it
  kNone,        // AF-SfMLearner's endoscopic models drop it
};
enum class RelativeDepthKind { kDisparity, kDepth };
enum class InferencePrecision {
  kFloat32,
  kBFloat16,
  kInt8,  // Monodepth2 only: the encoder in int8 from calibrated ranges (monodepth2_int8.h)
};

struct RelativeDepthOptions {
  InputNormalization normalization = InputNormalization::kMonodepth2;
  // What a TorchScript / ONNX model outputs (Monodepth2 is always a sigmoid disparity).
  RelativeDepthKind model_output = RelativeDepthKind::kDisparity;
  int threads = 0;             // intra-op threads; 0 = every core of the machine
  bool fold_batchnorm = true;  // fold batch norm into the convolutions at load time
  bool channels_last = true;   // NHWC tensors, the layout oneDNN's convolutions prefer
  InferencePrecision precision = InferencePrecision::kFloat32;
  std::string device = "cpu";  // "cpu", "cuda", "cuda:1" (with a CUDA build of LibTorch)

  // Throws InputError naming the field for a negative thread count or a device that is not
  // one or not available. (bf16 runs anywhere; it is fast only on CPUs with AVX512-BF16/AMX.)
  void Check() const;
};

// One prediction at the network's input size.
struct RelativeDepth {
  cv::Mat values;  // CV_32F, H x W
  RelativeDepthKind kind = RelativeDepthKind::kDisparity;
};

class RelativeDepthModel {
 public:
  virtual ~RelativeDepthModel() = default;

  // Predicts relative depth for each BGR image (CV_8UC3, as cv::imread gives it), resized to
  // `size` (sides multiples of 32; InputError otherwise) and fed as RGB in [0, 1]. The images
  // run as one batch. The result is at `size`.
  virtual std::vector<RelativeDepth> Predict(const std::vector<cv::Mat>& bgr_images,
                                             cv::Size size) const = 0;

  // The size the weights were trained at, when the checkpoint records it (else 0 x 0).
  virtual cv::Size TrainedSize() const { return {}; }
  virtual std::string Describe() const = 0;
};

// Loads a model: a directory holding Monodepth2's encoder.pth and depth.pth, a TorchScript
// file (.pt, .ts, .torchscript), or an ONNX file (.onnx). Sets the LibTorch thread count.
// Throws InputError naming the path for anything missing or unreadable, and for precision
// int8 with a model that is not a Monodepth2 folder or has no int8_ranges.json of its encoder.
std::unique_ptr<RelativeDepthModel> LoadRelativeDepthModel(const std::string& weights,
                                                           const RelativeDepthOptions& options);

// Monodepth2's disp_to_depth: depth = 1 / (1/max + (1/min - 1/max) * disp), for a sigmoid
// disparity in [0, 1] (Monodepth2: min 0.1, max 100; AF-SfMLearner: 0.1, 150). A depth output
// passes through. Throws InputError unless 0 < min_depth < max_depth.
cv::Mat ToDepth(const RelativeDepth& prediction, double min_depth, double max_depth);

// The inverse: a depth becomes the matching sigmoid disparity (values outside [min, max] clip).
cv::Mat ToDisparity(const RelativeDepth& prediction, double min_depth, double max_depth);

// The network input size a model runs at when none is given: the size its weights record they
// were trained at (`trained`, RelativeDepthModel::TrainedSize), else the paper's 320x256.
cv::Size DefaultNetworkSize(cv::Size trained);

// Throws OptionError "<option>: WxH: both sides must be positive multiples of 32" unless both
// sides of a network input size are positive multiples of 32.
void CheckNetworkInputSize(cv::Size size, const std::string& option);

// The command-line spellings: "monodepth2" | "none", "fp32" | "bf16", "disparity" | "depth".
// Throw InputError naming `option` for anything else.
InputNormalization ParseInputNormalization(const std::string& name, const std::string& option);
// The inverse: "monodepth2" | "none".
std::string ToString(InputNormalization normalization);
// "fp32", "bf16", "int8", or "auto" (AutoPicksBfloat16). Throws OptionError naming `option`
// for another name, or for bf16 where CheckBfloat16Runs refuses it.
InferencePrecision ParseInferencePrecision(const std::string& name, const std::string& option,
                                           const std::string& device = "cpu");
// What precision "auto" means on `device`, for inference and training alike: bf16 on a CPU
// device (IsCpuDevice: "cpu", "cpu:0") that has AVX512-BF16 or AMX (CpuHasFastBfloat16), fp32
// elsewhere, CUDA included.
bool AutoPicksBfloat16(const std::string& device);
// Throws OptionError naming `option` ("bf16: " and the reason) where bf16 cannot run on
// `device`: a CPU device where Bfloat16Refusal says why. CUDA is left to LibTorch.
void CheckBfloat16Runs(const std::string& device, const std::string& option);

// Whether this CPU runs bf16 natively (the avx512_bf16 or amx_bf16 flag of /proc/cpuinfo; false
// where that cannot be read, or where ONEDNN_MAX_CPU_ISA caps oneDNN below its bf16 ISA). There the
// shipped model's metric depth is the same to the third decimal in bf16 and 1.5-1.8 times faster
// (docs/results.md).
bool CpuHasFastBfloat16();
// Why bf16 cannot run on this CPU, or an empty string: a CPU that lists bf16 instructions while
// ONEDNN_MAX_CPU_ISA (DNNL_MAX_CPU_ISA) caps oneDNN below them, where LibTorch takes oneDNN's
// bf16 path and oneDNN refuses it. (Elsewhere bf16 runs; without the instructions, slowly.)
std::string Bfloat16Refusal();
// "fp32", "bf16" or "int8": the names ParseInferencePrecision reads.
std::string ToString(InferencePrecision precision);
RelativeDepthKind ParseRelativeDepthKind(const std::string& name, const std::string& option);

// Records the activation ranges of a Monodepth2 folder's fp32 encoder over calibration frames
// and writes them beside its weights (int8_calibration.h), for precision int8.
class Int8Calibrator {
 public:
  // Loads the model in `monodepth2_dir` (fp32, on the CPU, `threads` intra-op threads; 0 = all
  // cores). Throws InputError naming the folder when it is not a Monodepth2 folder.
  Int8Calibrator(const std::string& monodepth2_dir, InputNormalization normalization, int threads);
  ~Int8Calibrator();
  // Runs the encoder on a BGR frame resized to `size` (multiples of 32) and widens the ranges.
  void Add(const cv::Mat& bgr, cv::Size size);
  int frames() const;
  // The size the encoder file records it was trained at (else 0 x 0).
  cv::Size TrainedSize() const;
  // Writes monodepth2_dir/int8_ranges.json and returns its path. Throws InputError when no
  // frame was added, or when the file exists and `overwrite` is false.
  std::string Write(bool overwrite) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The input tensor a network is fed: BGR CV_8UC3 images resized to `size` (INTER_AREA when
// shrinking, bilinear otherwise), RGB, [0, 1], as one N x 3 x H x W float32 blob in a cv::Mat
// of N*3*H*W floats (4-D). Throws InputError for an empty or non-8-bit image.
cv::Mat ImagesToBlob(const std::vector<cv::Mat>& bgr_images, cv::Size size);

}  // namespace endoscale
