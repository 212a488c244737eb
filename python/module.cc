// The compiled part of the `endoscale` Python package (endoscale/_endoscale): the library's
// calls with NumPy arrays in and out. The package's __init__.py wraps the records this returns
// as text in Python objects. Every call that computes releases the GIL; arrays are checked
// (dtype, shape, layout) before it is released, and the library's InputError becomes a
// ValueError.

#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <chrono>
#include <memory>
#include <optional>
#include <string>
#include <utility>

#include "arrays.h"
#include "endoscale/core/calibration_io.h"
#include "endoscale/core/errors.h"
#include "endoscale/core/models.h"
#include "endoscale/core/timing.h"
#include "endoscale/core/version.h"
#include "endoscale/depth/depth_estimator.h"
#include "endoscale/depth/relative_depth.h"
#include "endoscale/io/ply.h"
#include "endoscale/metrics/depth_metrics.h"
#include "endoscale/pose/instrument_pose.h"
#include "endoscale/pose/pose_record.h"
#include "endoscale/record/frame_record.h"
#include "endoscale/run/frame_pipeline.h"
#include "endoscale/run/option_names.h"
#include "endoscale/segmentation/segmenter.h"

namespace endoscale::python {
namespace {

using Clock = std::chrono::steady_clock;

// The Python camera: the library's, and the file it was read from ("" when made in memory or
// resized), which the pipeline's records name.
struct PyCamera {
  Camera camera;
  std::string path;
};

// The Python argument an options field is set by, for OptionError messages ("radius_mm: must be
// > 0" rather than "InstrumentPoseOptions.radius_mm: ..."): run's option names, and the
// evaluation's own.
std::string ArgumentOfField(const std::string& field) {
  if (field == "DepthMetricsOptions.max_depth_mm") return "max_depth";
  return RunOptionName(field);
}

// Python (width, height) -> cv::Size, checked positive.
cv::Size SizeArg(const std::pair<int, int>& size, const char* name) {
  if (size.first <= 0 || size.second <= 0) {
    throw py::value_error(std::string(name) + ": (" + std::to_string(size.first) + ", " +
                          std::to_string(size.second) + "): width and height must be positive");
  }
  return {size.first, size.second};
}

DistortionModel ParseDistortion(const std::string& name) {
  if (name == "none") return DistortionModel::kNone;
  if (name == "plumb_bob") return DistortionModel::kPlumbBob;
  if (name == "fisheye") return DistortionModel::kFisheye;
  throw py::value_error("model: '" + name + "' is not none, plumb_bob or fisheye");
}

PyCamera MakeCamera(const py::array& K, const std::pair<int, int>& size, const py::object& dist,
                    const std::optional<std::string>& model) {
  const auto k = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(K);
  if (!k || k.ndim() != 2 || k.shape(0) != 3 || k.shape(1) != 3) {
    throw py::value_error("K: expected a 3x3 matrix");
  }
  CameraParams p;
  p.width = size.first;
  p.height = size.second;
  p.fx = k.at(0, 0);
  p.fy = k.at(1, 1);
  p.cx = k.at(0, 2);
  p.cy = k.at(1, 2);
  if (!dist.is_none()) {
    const auto d = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(dist);
    if (!d || d.ndim() != 1) throw py::value_error("dist: expected a 1-D list of coefficients");
    p.coeffs.assign(d.data(), d.data() + d.shape(0));
  }
  p.model = model              ? ParseDistortion(*model)
            : p.coeffs.empty() ? DistortionModel::kNone
                               : DistortionModel::kPlumbBob;
  if (p.model == DistortionModel::kNone && !p.coeffs.empty()) {
    throw py::value_error("dist: model 'none' takes no coefficients");
  }
  return {Camera(p, "camera"), ""};
}

py::array CameraK(const PyCamera& c) {
  py::array_t<double> k({3, 3});
  auto m = k.mutable_unchecked<2>();
  const Eigen::Matrix3d K = c.camera.K();
  for (int r = 0; r < 3; ++r)
    for (int col = 0; col < 3; ++col) m(r, col) = K(r, col);
  return k;
}

// (ceil(H / stride), ceil(W / stride), 3) float32: each sampled pixel's undistorted ray
// (x, y, 1), so that depth[::stride, ::stride, None] * rays are its points (mm).
py::array CameraRays(const PyCamera& c, int stride) {
  if (stride < 1) throw py::value_error("stride: must be >= 1");
  cv::Mat rays;
  {
    py::gil_scoped_release release;
    const cv::Mat xy = RayGrid(c.camera, stride);
    const cv::Mat ones(xy.size(), CV_32F, cv::Scalar(1));
    std::vector<cv::Mat> channels;
    cv::split(xy, channels);
    channels.push_back(ones);
    cv::merge(channels, rays);
  }
  return ToArray(rays);
}

// The optional image of the pose solver: BGR or grey, uint8.
cv::Mat OptionalImage(const py::object& image, const char* name) {
  if (image.is_none()) return {};
  return ViewUint8(py::array::ensure(image), name, 0);
}

std::string EstimatePosesRecord(const py::array& mask_array, const PyCamera& camera,
                                double radius_mm, const py::object& image_object) {
  InstrumentPoseOptions options;
  options.radius_mm = radius_mm;
  options.Check();
  const cv::Mat mask = MaskFromArray(mask_array, "mask");
  const cv::Mat image = OptionalImage(image_object, "image");
  py::gil_scoped_release release;
  const auto start = Clock::now();
  const PoseEstimate estimate = EstimateInstrumentPoses(mask, camera.camera, image, options);
  return RecordText(PoseFrameRecord("", estimate, {{"pose", MsSince(start)}}));
}

class PySegmenter {
 public:
  PySegmenter(const std::string& name, const std::optional<std::string>& weights,
              const std::string& head, int threads, const std::string& device) {
    SegmenterOptions o;
    o.name = name;
    o.weights = weights.value_or("");
    o.head = ParseSegmentationHead(head);
    o.threads = threads;
    o.device = device;
    o.Check();
    py::gil_scoped_release release;
    segmenter_ = MakeSegmenter(o);
  }
  py::array Segment(const py::array& image_array) const {
    const cv::Mat image = ViewUint8(image_array, "image", 3);
    cv::Mat mask;
    {
      py::gil_scoped_release release;
      mask = segmenter_->Segment(image).labels;  // what `endoscale segment` writes
    }
    return ToArray(mask);
  }
  std::string Describe() const { return segmenter_->Describe(); }

 private:
  std::unique_ptr<Segmenter> segmenter_;
};

std::string WeightsOrShipped(const std::optional<std::string>& weights) {
  if (weights) return *weights;
  const std::string shipped = ShippedDepthWeights();
  if (shipped.empty()) {
    throw py::value_error(
        "weights: no depth model given, and the shipped one (models/monodepth2_synth) was not "
        "found; set ENDOSCALE_MODELS_DIR or give the network's weights");
  }
  return shipped;
}

class PyDepthNetwork {
 public:
  PyDepthNetwork(const std::optional<std::string>& weights,
                 const std::optional<std::pair<int, int>>& size,
                 const std::optional<std::pair<int, int>>& fuse_size,
                 const std::optional<std::string>& precision, const std::optional<int>& threads,
                 const std::string& device, const std::string& normalize,
                 const std::string& model_output)
      : weights_(WeightsOrShipped(weights)) {
    RelativeDepthOptions m;
    m.normalization = ParseInputNormalization(normalize, "normalize");
    m.model_output = ParseRelativeDepthKind(model_output, "model_output");
    m.threads = threads.value_or(0);
    m.device = device;
    m.precision = ParseInferencePrecision(precision.value_or("auto"), "precision", device);
    m.Check();
    if (fuse_size) options_.fuse_size = SizeArg(*fuse_size, "fuse_size");
    {
      py::gil_scoped_release release;
      model_ = LoadRelativeDepthModel(weights_, m);
    }
    // As `endoscale depth`.
    options_.size = size ? SizeArg(*size, "size") : DefaultNetworkSize(model_->TrainedSize());
    options_.Check();
  }

  py::tuple Predict(const py::array& image_array, const std::string& kind) const {
    DepthEstimatorOptions options = options_;
    options.output_kind = ParseRelativeDepthKind(kind, "kind");
    const cv::Mat image = ViewUint8(image_array, "image", 3);
    DepthEstimate estimate;
    {
      py::gil_scoped_release release;
      estimate = EstimateRelativeDepth(*model_, image, options);
    }
    return py::make_tuple(ToArray(estimate.values),
                          estimate.kind == RelativeDepthKind::kDisparity ? "disparity" : "depth");
  }

  std::string Describe() const { return model_->Describe(); }
  std::pair<int, int> Size() const { return {options_.size.width, options_.size.height}; }
  const std::string& weights() const { return weights_; }

 private:
  std::string weights_;
  DepthEstimatorOptions options_;
  std::unique_ptr<RelativeDepthModel> model_;
};

// Keyword argument `key` as a T, or `fallback` when it is absent or None; a value of another
// type is a TypeError naming the argument.
template <typename T>
T KeywordOr(const py::dict& kw, const char* key, T fallback, const char* expected) {
  if (!kw.contains(key) || kw[key].is_none()) return fallback;
  try {
    return kw[key].cast<T>();
  } catch (const py::cast_error&) {
    throw py::type_error(std::string(key) + ": expected " + expected + ", got " +
                         py::str(py::type::of(kw[key]).attr("__name__")).cast<std::string>());
  }
}

// The options of `endoscale run` from the pipeline's keyword arguments (the same defaults).
RunOptions PipelineOptions(const PyCamera& camera, const py::dict& kw) {
  RunOptions o;
  o.camera_path = camera.path;
  const auto get = [&kw](const char* key) -> py::object {
    return kw.contains(key) ? py::object(kw[key]) : py::object(py::none());
  };
  const auto string_or = [&](const char* key, const std::string& fallback) {
    return KeywordOr<std::string>(kw, key, fallback, "a str");
  };
  const auto number = [&](const char* key, double fallback) {
    return KeywordOr<double>(kw, key, fallback, "a number");
  };
  const auto size_of = [&](const char* key, cv::Size fallback) {
    if (get(key).is_none()) return fallback;
    return SizeArg(KeywordOr<std::pair<int, int>>(kw, key, {0, 0}, "(width, height)"), key);
  };
  o.frame.pose.radius_mm = number("radius_mm", o.frame.pose.radius_mm);
  o.weights = string_or("weights", "");
  o.segmenter.name = string_or("segmenter", "color");
  o.segmenter.weights = string_or("seg_weights", "");
  o.segmenter.head = ParseSegmentationHead(string_or("head", "parts"));
  o.frame.fit.model = ParseScaleModel(string_or("scale_model", "scale"), "scale_model");
  const std::string preset = string_or("preset", "fast");
  if (preset != "fast" && preset != "paper") {
    throw py::value_error("preset: '" + preset + "' is not fast or paper");
  }
  if (preset == "paper") o.depth.fuse_size = {480, 384};  // `run --preset paper`
  o.depth.size = size_of("size", o.depth.size);
  o.depth.fuse_size = size_of("fuse_size", o.depth.fuse_size);
  o.model.normalization =
      ParseInputNormalization(string_or("normalize", "monodepth2"), "normalize");
  o.model.threads = KeywordOr<int>(kw, "threads", o.model.threads, "an int");
  o.model.device = string_or("device", "cpu");
  o.model.precision = ResolvePrecision(string_or("precision", "auto"), "precision", o);
  o.tracker.time_constant_frames = number("scale_time_constant", o.tracker.time_constant_frames);
  o.frame.shaft_check.max_log_disagreement =
      number("max_shaft_disagreement", o.frame.shaft_check.max_log_disagreement);
  o.tracker.map_log_std = number("map_log_std", o.tracker.map_log_std);
  o.max_depth_mm = number("max_depth_mm", o.max_depth_mm);
  o.field_stop.enabled = KeywordOr<bool>(kw, "field_stop", o.field_stop.enabled, "a bool");
  o.refine_edges_on_image = KeywordOr<bool>(kw, "refine_edges", o.refine_edges_on_image, "a bool");
  return o;
}

class PyPipeline {
 public:
  PyPipeline(const PyCamera& camera, const py::dict& kw) {
    RunOptions options = PipelineOptions(camera, kw);
    py::gil_scoped_release release;
    pipeline_ = std::make_unique<FramePipeline>(std::move(options), camera.camera);
  }

  // (depth_mm, relative or None when the caller gave it, relative_kind, the record's text).
  py::tuple Process(const py::array& image_array, const py::object& mask_object,
                    const py::object& relative_object, const std::string& relative_kind,
                    const std::optional<std::string>& frame) {
    const cv::Mat image = ViewUint8(image_array, "image", 3);
    FrameGivenInputs given;
    if (!mask_object.is_none()) given.mask = MaskFromArray(py::array::ensure(mask_object), "mask");
    if (!relative_object.is_none()) {
      given.relative = ViewFloat32(py::array::ensure(relative_object), "relative");
      given.relative_kind = ParseRelativeDepthKind(relative_kind, "relative_kind");
    }
    FramePipelineResult r;
    std::string record;
    {
      py::gil_scoped_release release;
      r = pipeline_->Process(image, given, frame.value_or(""));
      record = RecordText(r.record);
    }
    const char* kind = r.relative_kind == RelativeDepthKind::kDisparity ? "disparity" : "depth";
    return py::make_tuple(ToArray(std::move(r.depth_mm)),
                          given.relative.empty() ? py::object(ToArray(std::move(r.relative)))
                                                 : py::object(py::none()),
                          kind, record);
  }

  void Reset() { pipeline_->Reset(); }
  int frames_processed() const { return pipeline_->frames_processed(); }
  const std::string& field_stop() const { return pipeline_->field_stop_note(); }

 private:
  std::unique_ptr<FramePipeline> pipeline_;
};

py::object MetricsDict(const Expected<DepthMetrics>& m) {
  if (!m) return py::none();
  py::dict d;
  d["abs_rel"] = m->abs_rel;
  d["sq_rel"] = m->sq_rel;
  d["rmse"] = m->rmse;
  d["rmse_log"] = m->rmse_log;
  d["mae"] = m->mae;
  d["a1"] = m->a1;
  d["a2"] = m->a2;
  d["a3"] = m->a3;
  d["ratio"] = m->ratio;
  d["counted"] = m->counted;
  d["unknown"] = m->unknown;
  return d;
}

py::dict DepthMetricsOf(const py::array& pred_array, const py::array& gt_array, double max_depth) {
  const cv::Mat pred = FloatMapFromArray(pred_array, "pred");
  const cv::Mat gt = FloatMapFromArray(gt_array, "gt");
  if (pred.size() != gt.size()) {
    throw py::value_error("pred: shape (" + std::to_string(pred.rows) + ", " +
                          std::to_string(pred.cols) + "), gt (" + std::to_string(gt.rows) + ", " +
                          std::to_string(gt.cols) + "): they must be the same");
  }
  DepthMetricsOptions metric;
  metric.max_depth_mm = max_depth;
  metric.Check();
  DepthMetricsOptions median = metric;
  median.median_scaling = true;
  std::optional<Expected<DepthMetrics>> a, b;
  {
    py::gil_scoped_release release;
    a = ComputeDepthMetrics(pred, gt, metric);
    b = ComputeDepthMetrics(pred, gt, median);
  }
  py::dict d;
  d["metric"] = MetricsDict(*a);
  d["median_scaled"] = MetricsDict(*b);
  if (!*a) d["reason"] = a->error().reason;
  return d;
}

}  // namespace
}  // namespace endoscale::python

PYBIND11_MODULE(_endoscale, m) {
  using namespace endoscale;
  using namespace endoscale::python;
  m.doc() = "endoscale's compiled core; use the endoscale package.";
  m.attr("__version__") = EndoscaleVersion();

  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const OptionError& e) {
      const std::string message = ArgumentOfField(e.field()) + ": " + e.problem();
      PyErr_SetString(PyExc_ValueError, message.c_str());
    } catch (const InputError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });

  py::class_<PyCamera>(m, "Camera")
      .def(py::init(&MakeCamera), py::arg("K"), py::arg("size"), py::arg("dist") = py::none(),
           py::arg("model") = py::none())
      .def_static(
          "load",
          [](const std::string& path, const std::optional<std::pair<int, int>>& size) {
            const std::pair<int, int> s = size.value_or(std::pair<int, int>{0, 0});
            return PyCamera{LoadCamera(path, s.first, s.second), path};
          },
          py::arg("path"), py::arg("size") = py::none())
      .def_property_readonly("K", &CameraK)
      .def_property_readonly("dist",
                             [](const PyCamera& c) {
                               const auto& k = c.camera.params().coeffs;
                               py::array_t<double> d(static_cast<py::ssize_t>(k.size()));
                               std::copy(k.begin(), k.end(), d.mutable_data());
                               return d;
                             })
      .def_property_readonly("model",
                             [](const PyCamera& c) { return ToString(c.camera.params().model); })
      .def_property_readonly(
          "size",
          [](const PyCamera& c) { return py::make_tuple(c.camera.width(), c.camera.height()); })
      .def_property_readonly("width", [](const PyCamera& c) { return c.camera.width(); })
      .def_property_readonly("height", [](const PyCamera& c) { return c.camera.height(); })
      .def_property_readonly("path", [](const PyCamera& c) { return c.path; })
      .def(
          "resized",
          [](const PyCamera& c, int width, int height) {
            return PyCamera{c.camera.Resized(width, height), ""};
          },
          py::arg("width"), py::arg("height"))
      .def("rays", &CameraRays, py::arg("stride") = 1)
      .def("__repr__", [](const PyCamera& c) {
        const CameraParams& p = c.camera.params();
        return "Camera(" + std::to_string(p.width) + "x" + std::to_string(p.height) +
               ", fx=" + py::repr(py::float_(p.fx)).cast<std::string>() +
               ", fy=" + py::repr(py::float_(p.fy)).cast<std::string>() +
               ", model=" + ToString(p.model) + (c.path.empty() ? "" : ", path=" + c.path) + ")";
      });

  m.def("_estimate_poses", &EstimatePosesRecord, py::arg("mask"), py::arg("camera"),
        py::arg("radius_mm") = 4.5, py::arg("image") = py::none());

  py::class_<PySegmenter>(m, "Segmenter")
      .def(py::init<const std::string&, const std::optional<std::string>&, const std::string&, int,
                    const std::string&>(),
           py::arg("name") = "color", py::arg("weights") = py::none(), py::arg("head") = "parts",
           py::arg("threads") = 0, py::arg("device") = "cpu")
      .def("segment", &PySegmenter::Segment, py::arg("image"))
      .def("__repr__", [](const PySegmenter& s) { return "Segmenter(" + s.Describe() + ")"; });

  py::class_<PyDepthNetwork>(m, "DepthNetwork")
      .def(py::init<const std::optional<std::string>&, const std::optional<std::pair<int, int>>&,
                    const std::optional<std::pair<int, int>>&, const std::optional<std::string>&,
                    const std::optional<int>&, const std::string&, const std::string&,
                    const std::string&>(),
           py::arg("weights") = py::none(), py::arg("size") = py::none(),
           py::arg("fuse_size") = py::none(), py::arg("precision") = py::none(),
           py::arg("threads") = py::none(), py::arg("device") = "cpu",
           py::arg("normalize") = "monodepth2", py::arg("model_output") = "disparity")
      .def("predict", &PyDepthNetwork::Predict, py::arg("image"), py::arg("kind") = "disparity")
      .def_property_readonly("size", &PyDepthNetwork::Size)
      .def_property_readonly("weights", &PyDepthNetwork::weights)
      .def("__repr__",
           [](const PyDepthNetwork& n) { return "DepthNetwork(" + n.Describe() + ")"; });

  py::class_<PyPipeline>(m, "_Pipeline")
      .def(py::init<const PyCamera&, const py::dict&>())
      .def("process", &PyPipeline::Process, py::arg("image"), py::arg("mask") = py::none(),
           py::arg("relative") = py::none(), py::arg("relative_kind") = "disparity",
           py::arg("frame") = py::none())
      .def("reset", &PyPipeline::Reset)
      .def_property_readonly("frames_processed", &PyPipeline::frames_processed)
      .def_property_readonly("field_stop", &PyPipeline::field_stop);

  m.def("depth_metrics", &DepthMetricsOf, py::arg("pred"), py::arg("gt"),
        py::arg("max_depth") = 150.0);
}
