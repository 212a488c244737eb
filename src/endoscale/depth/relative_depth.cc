#include "endoscale/depth/relative_depth.h"

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <c10/core/InferenceMode.h>
#include <torch/script.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "endoscale/checkpoint/device.h"
#include "endoscale/core/errors.h"
#include "endoscale/core/machine.h"
#include "endoscale/core/threads.h"
#include "endoscale/depth/monodepth2_network.h"
#include "endoscale/io/files.h"

namespace endoscale {

void RelativeDepthOptions::Check() const {
  if (threads < 0)
    throw OptionError("RelativeDepthOptions.threads", "must be >= 0 (0 = all cores)");
  CheckDevice("RelativeDepthOptions.device", device);
}

namespace {

void CheckNetworkSize(cv::Size size) { CheckNetworkInputSize(size, "network input"); }

at::Tensor BlobToTensor(const cv::Mat& blob) {
  return at::from_blob(const_cast<float*>(blob.ptr<float>()),
                       {blob.size[0], blob.size[1], blob.size[2], blob.size[3]}, at::kFloat);
}

std::vector<RelativeDepth> SplitBatch(const at::Tensor& out, RelativeDepthKind kind) {
  // out: N x 1 x H x W (or N x H x W) float32 on the CPU
  const at::Tensor t = out.to(at::kCPU, at::kFloat).contiguous();
  const int64_t n = t.size(0), h = t.size(t.dim() - 2), w = t.size(t.dim() - 1);
  std::vector<RelativeDepth> result;
  for (int64_t i = 0; i < n; ++i) {
    RelativeDepth r;
    r.kind = kind;
    r.values = cv::Mat(static_cast<int>(h), static_cast<int>(w), CV_32F,
                       const_cast<float*>(t.data_ptr<float>() + i * h * w))
                   .clone();
    result.push_back(std::move(r));
  }
  return result;
}

class Monodepth2Model final : public RelativeDepthModel {
 public:
  Monodepth2Model(const std::string& dir, const RelativeDepthOptions& options)
      : network_(Monodepth2Network::FromDirectory(dir, options)),
        dir_(dir),
        int8_(options.precision == InferencePrecision::kInt8) {}

  std::vector<RelativeDepth> Predict(const std::vector<cv::Mat>& images,
                                     cv::Size size) const override {
    CheckNetworkSize(size);
    const cv::Mat blob = ImagesToBlob(images, size);
    c10::InferenceMode guard;
    return SplitBatch(network_.Forward(BlobToTensor(blob)).front(), RelativeDepthKind::kDisparity);
  }
  cv::Size TrainedSize() const override {
    return {network_.trained_width(), network_.trained_height()};
  }
  std::string Describe() const override {
    return std::string("Monodepth2 (ResNet18") + (int8_ ? ", int8 encoder" : "") + ") from " + dir_;
  }

 private:
  Monodepth2Network network_;
  std::string dir_;
  bool int8_ = false;
};

class TorchScriptModel final : public RelativeDepthModel {
 public:
  TorchScriptModel(const std::string& path, const RelativeDepthOptions& options)
      : options_(options), path_(path) {
    try {
      module_ = torch::jit::load(path, at::Device(options.device));
    } catch (const c10::Error& e) {
      throw InputError(
          path, std::string("cannot load TorchScript module: ") + e.what_without_backtrace());
    }
    module_.eval();
  }

  std::vector<RelativeDepth> Predict(const std::vector<cv::Mat>& images,
                                     cv::Size size) const override {
    CheckNetworkSize(size);
    const cv::Mat blob = ImagesToBlob(images, size);
    c10::InferenceMode guard;
    at::Tensor x = BlobToTensor(blob).to(at::Device(options_.device));
    if (options_.normalization == InputNormalization::kMonodepth2) x = (x - 0.45) / 0.225;
    const c10::IValue out = const_cast<torch::jit::Module&>(module_).forward({x});
    return SplitBatch(FirstTensor(out), options_.model_output);
  }
  std::string Describe() const override { return "TorchScript module " + path_; }

 private:
  // Networks return a tensor, a tuple / list (the finest scale first) or a dict.
  at::Tensor FirstTensor(const c10::IValue& v) const {
    if (v.isTensor()) return v.toTensor();
    if (v.isTuple() && !v.toTupleRef().elements().empty()) {
      return FirstTensor(v.toTupleRef().elements()[0]);
    }
    if (v.isList() && v.toListRef().size() > 0) return FirstTensor(v.toListRef()[0]);
    if (v.isGenericDict() && v.toGenericDict().size() > 0) {
      return FirstTensor(v.toGenericDict().begin()->value());
    }
    throw InputError(path_, "the module's output holds no tensor");
  }

  torch::jit::Module module_;
  RelativeDepthOptions options_;
  std::string path_;
};

class OnnxModel final : public RelativeDepthModel {
 public:
  OnnxModel(const std::string& path, const RelativeDepthOptions& options)
      : options_(options), path_(path) {
    try {
      net_ = cv::dnn::readNetFromONNX(path);
    } catch (const cv::Exception& e) {
      throw InputError(path, std::string("cannot load ONNX model: ") + e.what());
    }
  }
  std::vector<RelativeDepth> Predict(const std::vector<cv::Mat>& images,
                                     cv::Size size) const override {
    CheckNetworkSize(size);
    cv::Mat blob = ImagesToBlob(images, size);
    if (options_.normalization == InputNormalization::kMonodepth2) {
      blob = (blob - 0.45) / 0.225;
    }
    net_.setInput(blob);
    const cv::Mat out = net_.forward();  // N x 1 x H x W
    std::vector<RelativeDepth> result;
    const int h = out.size[out.dims - 2], w = out.size[out.dims - 1];
    for (int i = 0; i < out.size[0]; ++i) {
      RelativeDepth r;
      r.kind = options_.model_output;
      r.values = cv::Mat(h, w, CV_32F, const_cast<float*>(out.ptr<float>(i))).clone();
      result.push_back(std::move(r));
    }
    return result;
  }
  std::string Describe() const override { return "ONNX model " + path_ + " (OpenCV DNN)"; }

 private:
  mutable cv::dnn::Net net_;
  RelativeDepthOptions options_;
  std::string path_;
};

}  // namespace

void CheckNetworkInputSize(cv::Size size, const std::string& option) {
  if (size.width <= 0 || size.height <= 0 || size.width % 32 || size.height % 32) {
    throw OptionError(option, std::to_string(size.width) + "x" + std::to_string(size.height) +
                                  ": both sides must be positive multiples of 32");
  }
}

InputNormalization ParseInputNormalization(const std::string& name, const std::string& option) {
  if (name == "monodepth2") return InputNormalization::kMonodepth2;
  if (name == "none") return InputNormalization::kNone;
  throw OptionError(option, "'" + name + "' is not monodepth2 or none");
}

namespace {

// oneDNN's ISA cap (ONEDNN_MAX_CPU_ISA, or DNNL_MAX_CPU_ISA before oneDNN 2.0) as
// "VARIABLE=value" when it rules out bf16 instructions, else empty: oneDNN then has no bf16
// convolution at all, and LibTorch's bf16 pass fails ("could not create a primitive descriptor
// iterator") on a CPU that lists avx512_bf16.
std::string OneDnnCapBelowBfloat16() {
  for (const char* variable : {"ONEDNN_MAX_CPU_ISA", "DNNL_MAX_CPU_ISA"}) {
    const char* value = std::getenv(variable);
    if (!value || !*value) continue;
    std::string isa(value);
    std::transform(isa.begin(), isa.end(), isa.begin(),
                   [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
    const bool below = isa == "SSE41" || isa == "AVX" || isa.rfind("AVX2", 0) == 0 ||
                       isa == "AVX512_CORE" || isa == "AVX512_CORE_VNNI" || isa == "AVX512_MIC" ||
                       isa == "AVX512_MIC_4OPS";
    return below ? std::string(variable) + "=" + value : std::string();
  }
  return "";
}

// Whether /proc/cpuinfo lists avx512_bf16 or amx_bf16 (false where it cannot be read).
bool CpuListsBfloat16() {
  static const bool has = [] {
    std::istringstream flags(CpuInfoField("flags"));
    for (std::string flag; flags >> flag;) {
      if (flag == "avx512_bf16" || flag == "amx_bf16") return true;
    }
    return false;
  }();
  return has;
}

}  // namespace

std::string ToString(InputNormalization normalization) {
  return normalization == InputNormalization::kNone ? "none" : "monodepth2";
}

cv::Size DefaultNetworkSize(cv::Size trained) {
  return trained.area() > 0 ? trained : cv::Size(320, 256);
}

std::string Bfloat16Refusal() {
  const std::string cap = OneDnnCapBelowBfloat16();
  if (cap.empty() || !CpuListsBfloat16()) return "";
  return cap +
         " holds oneDNN below the bf16 instructions this CPU has, and LibTorch's bf16 "
         "convolutions then fail inside oneDNN: unset it, or use fp32";
}

bool CpuHasFastBfloat16() { return CpuListsBfloat16() && OneDnnCapBelowBfloat16().empty(); }

std::string ToString(InferencePrecision precision) {
  switch (precision) {
    case InferencePrecision::kFloat32:
      return "fp32";
    case InferencePrecision::kBFloat16:
      return "bf16";
    case InferencePrecision::kInt8:
      return "int8";
  }
  return "unknown";  // not reached: every enumerator is named above
}

bool AutoPicksBfloat16(const std::string& device) {
  return IsCpuDevice(device) && CpuHasFastBfloat16();
}

void CheckBfloat16Runs(const std::string& device, const std::string& option) {
  const std::string refusal = IsCpuDevice(device) ? Bfloat16Refusal() : std::string();
  if (!refusal.empty()) throw OptionError(option, "bf16: " + refusal);
}

InferencePrecision ParseInferencePrecision(const std::string& name, const std::string& option,
                                           const std::string& device) {
  if (name == "fp32") return InferencePrecision::kFloat32;
  if (name == "bf16") {
    CheckBfloat16Runs(device, option);
    return InferencePrecision::kBFloat16;
  }
  if (name == "int8") return InferencePrecision::kInt8;
  if (name == "auto") {
    return AutoPicksBfloat16(device) ? InferencePrecision::kBFloat16 : InferencePrecision::kFloat32;
  }
  throw OptionError(option, "'" + name + "' is not auto, fp32, bf16 or int8");
}

RelativeDepthKind ParseRelativeDepthKind(const std::string& name, const std::string& option) {
  if (name == "disparity") return RelativeDepthKind::kDisparity;
  if (name == "depth") return RelativeDepthKind::kDepth;
  throw OptionError(option, "'" + name + "' is not disparity or depth");
}

struct Int8Calibrator::Impl {
  std::string dir;
  Monodepth2Network network;
  Int8Calibration calibration;
  std::vector<std::string> sizes;
};

namespace {

RelativeDepthOptions CalibrationOptions(InputNormalization normalization, int threads) {
  RelativeDepthOptions o;
  o.normalization = normalization;
  o.threads = threads;
  o.precision = InferencePrecision::kFloat32;
  return o;
}

}  // namespace

Int8Calibrator::Int8Calibrator(const std::string& dir, InputNormalization normalization,
                               int threads) {
  if (!std::filesystem::is_regular_file(dir + "/encoder.pth")) {
    throw InputError(dir, "int8 calibration needs a Monodepth2 folder (encoder.pth, depth.pth)");
  }
  at::set_num_threads(ResolveThreadCount(threads));  // LibTorch's default is one thread
  KeepFreedMemoryForReuse();
  impl_ = std::make_unique<Impl>(
      Impl{dir,
           Monodepth2Network::FromDirectory(dir, CalibrationOptions(normalization, threads)),
           {},
           {}});
  impl_->calibration.encoder_digest = FileDigest(dir + "/encoder.pth");
  impl_->calibration.normalization = ToString(normalization);
}

Int8Calibrator::~Int8Calibrator() = default;

void Int8Calibrator::Add(const cv::Mat& bgr, cv::Size size) {
  CheckNetworkSize(size);
  const cv::Mat blob = ImagesToBlob({bgr}, size);
  c10::InferenceMode guard;
  impl_->network.RecordEncoderRanges(BlobToTensor(blob), impl_->calibration.ranges);
  ++impl_->calibration.images;
  const std::string text = std::to_string(size.width) + "x" + std::to_string(size.height);
  if (std::find(impl_->sizes.begin(), impl_->sizes.end(), text) == impl_->sizes.end()) {
    impl_->sizes.push_back(text);
  }
}

int Int8Calibrator::frames() const { return impl_->calibration.images; }

cv::Size Int8Calibrator::TrainedSize() const {
  return {impl_->network.trained_width(), impl_->network.trained_height()};
}

std::string Int8Calibrator::Write(bool overwrite) const {
  const std::string path = impl_->dir + "/" + kInt8RangesFile;
  if (impl_->calibration.images == 0) throw InputError(path, "no calibration frame was given");
  if (!overwrite && std::filesystem::exists(path)) {
    throw InputError(path, "exists (give --overwrite to replace it)");
  }
  Int8Calibration c = impl_->calibration;
  for (const std::string& s : impl_->sizes) c.sizes += (c.sizes.empty() ? "" : ",") + s;
  WriteInt8Calibration(path, c);
  return path;
}

cv::Mat ImagesToBlob(const std::vector<cv::Mat>& bgr_images, cv::Size size) {
  if (bgr_images.empty()) throw InputError("images", "no image to predict on");
  const int n = static_cast<int>(bgr_images.size());
  const int dims[4] = {n, 3, size.height, size.width};
  cv::Mat blob(4, dims, CV_32F);
  for (int i = 0; i < n; ++i) {
    const cv::Mat& bgr = bgr_images[i];
    if (bgr.empty() || bgr.type() != CV_8UC3) {
      throw InputError("image " + std::to_string(i), "must be a non-empty 8-bit BGR image");
    }
    cv::Mat resized = bgr;
    if (bgr.size() != size) {
      const bool shrink = size.width < bgr.cols && size.height < bgr.rows;
      cv::resize(bgr, resized, size, 0, 0, shrink ? cv::INTER_AREA : cv::INTER_LINEAR);
    }
    std::vector<cv::Mat> planes(3);
    for (int c = 0; c < 3; ++c) {
      // RGB plane c is BGR channel 2 - c.
      planes[c] = cv::Mat(size, CV_32F, blob.ptr<float>(i, c));
    }
    std::vector<cv::Mat> channels;
    cv::split(resized, channels);
    for (int c = 0; c < 3; ++c) channels[2 - c].convertTo(planes[c], CV_32F, 1.0 / 255.0);
  }
  return blob;
}

std::unique_ptr<RelativeDepthModel> LoadRelativeDepthModel(const std::string& weights,
                                                           const RelativeDepthOptions& options) {
  options.Check();
  at::set_num_threads(ResolveThreadCount(options.threads));  // LibTorch's default is one thread
  KeepFreedMemoryForReuse();  // each frame's tensors would page-fault again (threads.h)
  namespace fs = std::filesystem;
  if (!fs::exists(weights)) throw InputError(weights, "weights not found");
  if (fs::is_directory(weights)) {
    for (const char* f : {"encoder.pth", "depth.pth"}) {
      if (!fs::exists(fs::path(weights) / f)) {
        throw InputError(weights, std::string("a Monodepth2 weights folder needs ") + f);
      }
    }
    return std::make_unique<Monodepth2Model>(weights, options);
  }
  if (options.precision == InferencePrecision::kInt8) {
    throw InputError(weights,
                     "int8 is for Monodepth2 folders only (calibrated with endoscale "
                     "depth --calibrate-int8); use fp32 or bf16 for this model");
  }
  const std::string ext = fs::path(weights).extension().string();
  if (ext == ".onnx") return std::make_unique<OnnxModel>(weights, options);
  if (ext == ".pt" || ext == ".ts" || ext == ".torchscript" || ext == ".pth") {
    return std::make_unique<TorchScriptModel>(weights, options);
  }
  throw InputError(weights,
                   "unknown weights: expected a Monodepth2 folder (encoder.pth + "
                   "depth.pth), a TorchScript file (.pt) or an ONNX file (.onnx)");
}

namespace {
void CheckDepthRange(double min_depth, double max_depth) {
  if (!(min_depth > 0 && max_depth > min_depth)) {
    throw OptionError("min_depth", "and max_depth: need 0 < min_depth < max_depth, got " +
                                       std::to_string(min_depth) + " and " +
                                       std::to_string(max_depth));
  }
}
}  // namespace

cv::Mat ToDepth(const RelativeDepth& prediction, double min_depth, double max_depth) {
  CheckDepthRange(min_depth, max_depth);
  if (prediction.kind == RelativeDepthKind::kDepth) return prediction.values.clone();
  const double min_disp = 1.0 / max_depth, max_disp = 1.0 / min_depth;
  cv::Mat scaled = min_disp + (max_disp - min_disp) * prediction.values;
  cv::Mat depth;
  cv::divide(1.0, scaled, depth);
  return depth;
}

cv::Mat ToDisparity(const RelativeDepth& prediction, double min_depth, double max_depth) {
  CheckDepthRange(min_depth, max_depth);
  if (prediction.kind == RelativeDepthKind::kDisparity) return prediction.values.clone();
  const double min_disp = 1.0 / max_depth, max_disp = 1.0 / min_depth;
  cv::Mat inverse;
  cv::divide(1.0, cv::max(prediction.values, min_depth), inverse);
  cv::Mat disp = (inverse - min_disp) / (max_disp - min_disp);
  return cv::min(cv::max(disp, 0.0), 1.0);
}

}  // namespace endoscale
