#include "endoscale/core/calibration_io.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <future>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <sstream>
#include <thread>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

struct MatrixField {
  int rows = 0;
  int cols = 0;
  std::vector<double> data;
};

// Reads a matrix stored either as an opencv-matrix / ROS map {rows, cols, data} or as a plain
// sequence of numbers (then rows = 1).
MatrixField ReadMatrix(const cv::FileNode& node, const std::string& path, const std::string& key) {
  MatrixField m;
  cv::FileNode data = node;
  if (node.isMap()) {
    data = node["data"];
    if (data.empty() || !data.isSeq()) throw InputError(path, key + ": has no 'data' list");
    if (!node["rows"].isInt() || !node["cols"].isInt()) {
      throw InputError(path, key + ": 'rows' and 'cols' must be integers");
    }
    m.rows = static_cast<int>(node["rows"]);
    m.cols = static_cast<int>(node["cols"]);
  } else if (!node.isSeq()) {
    throw InputError(path, key + ": expected a matrix or a list of numbers");
  }
  for (const auto& item : data) {
    if (!item.isReal() && !item.isInt()) throw InputError(path, key + ": non-numeric entry");
    m.data.push_back(static_cast<double>(item));
  }
  if (!node.isMap()) {
    m.rows = 1;
    m.cols = static_cast<int>(m.data.size());
  }
  if (m.rows * m.cols != static_cast<int>(m.data.size())) {
    throw InputError(path, key + ": declares " + std::to_string(m.rows) + "x" +
                               std::to_string(m.cols) + " but holds " +
                               std::to_string(m.data.size()) + " values");
  }
  for (double v : m.data) {
    if (!std::isfinite(v)) throw InputError(path, key + ": contains a value that is not finite");
  }
  return m;
}

// First of `keys` present in the file, or nullopt.
std::optional<std::string> FirstKey(const cv::FileStorage& fs,
                                    std::initializer_list<const char*> keys) {
  for (const char* key : keys) {
    if (!fs[key].empty()) return std::string(key);
  }
  return std::nullopt;
}

int ReadPositiveInt(const cv::FileNode& node, const std::string& path, const std::string& key) {
  if (!node.isInt() && !node.isReal()) throw InputError(path, key + ": must be a number");
  const double v = static_cast<double>(node);
  if (!(v > 0) || v != std::floor(v)) {
    throw InputError(path, key + ": must be a positive integer, got " + std::to_string(v));
  }
  return static_cast<int>(v);
}

DistortionModel ParseModel(const std::string& name, const std::string& path) {
  if (name == "plumb_bob" || name == "rational_polynomial" || name == "radtan" ||
      name == "pinhole") {
    return DistortionModel::kPlumbBob;
  }
  if (name == "fisheye" || name == "equidistant" || name == "kannala_brandt") {
    return DistortionModel::kFisheye;
  }
  if (name == "none") return DistortionModel::kNone;
  throw InputError(path, "distortion_model: unknown model '" + name +
                             "' (expected plumb_bob, rational_polynomial, fisheye/equidistant "
                             "or none)");
}

void ReadImageSize(const cv::FileStorage& fs, const std::string& path, CameraParams& p,
                   int fallback_width, int fallback_height) {
  if (!fs["image_width"].empty() || !fs["image_height"].empty()) {
    if (fs["image_width"].empty()) throw InputError(path, "image_width: missing");
    if (fs["image_height"].empty()) throw InputError(path, "image_height: missing");
    p.width = ReadPositiveInt(fs["image_width"], path, "image_width");
    p.height = ReadPositiveInt(fs["image_height"], path, "image_height");
    return;
  }
  if (fs["image_size"].empty()) {
    if (fallback_width > 0 && fallback_height > 0) {
      p.width = fallback_width;
      p.height = fallback_height;
      return;
    }
    throw InputError(path, "image_width: missing (nor is there an image_size)");
  }
  const MatrixField size = ReadMatrix(fs["image_size"], path, "image_size");
  if (size.data.size() != 2 || !(size.data[0] > 0) || !(size.data[1] > 0)) {
    throw InputError(path, "image_size: expected two positive numbers");
  }
  // Writers disagree on the order (cv::Size is width, height; SCARED writes height, width).
  const double a = size.data[0], b = size.data[1];
  const double off_wh = std::abs(p.cx - a / 2) + std::abs(p.cy - b / 2);
  const double off_hw = std::abs(p.cx - b / 2) + std::abs(p.cy - a / 2);
  p.width = static_cast<int>(off_wh <= off_hw ? a : b);
  p.height = static_cast<int>(off_wh <= off_hw ? b : a);
}

// How long OpenCV's parser may take over a calibration file (it takes milliseconds).
constexpr auto kParseDeadline = std::chrono::seconds(5);

// The file parsed by cv::FileStorage on a thread of its own, waited for until kParseDeadline:
// OpenCV 4.6's YAML parser loops forever on some malformed files (fuzz/fuzz_calibration found
// " ---x\n:r\n -"), and a calibration must fail, not hang the tool. A parser that does not
// finish cannot be stopped: its thread is left behind (it ends with the process).
std::shared_ptr<cv::FileStorage> ParseStorage(const std::string& path) {
  // OpenCV's YAML reader wants a "%YAML" directive, which ROS camera_info files lack: give
  // it one.
  const std::string ext = std::filesystem::path(path).extension().string();
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  const std::string content = text.str();
  const bool add_directive = (ext == ".yaml" || ext == ".yml") && content.rfind("%YAML", 0) != 0;
  auto done = std::make_shared<std::promise<std::shared_ptr<cv::FileStorage>>>();
  std::future<std::shared_ptr<cv::FileStorage>> result = done->get_future();
  std::thread([done, add_directive, content, path] {
    try {
      auto fs = std::make_shared<cv::FileStorage>();
      if (add_directive) {
        fs->open("%YAML:1.0\n---\n" + content,
                 cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
      } else {
        fs->open(path, cv::FileStorage::READ);
      }
      done->set_value(fs);
    } catch (...) {
      done->set_exception(std::current_exception());
    }
  }).detach();
  if (result.wait_for(kParseDeadline) != std::future_status::ready) {
    throw InputError(path, "cannot parse: OpenCV's parser did not finish in " +
                               std::to_string(kParseDeadline.count()) +
                               " s (a malformed file: check its YAML / JSON syntax)");
  }
  return result.get();  // rethrows the parser's exception
}

Camera ParseCamera(const std::string& path, int fallback_width, int fallback_height) {
  std::shared_ptr<cv::FileStorage> storage;
  try {
    storage = ParseStorage(path);
  } catch (const cv::Exception& e) {
    throw InputError(path, std::string("cannot parse: ") + e.err);
  }
  cv::FileStorage& fs = *storage;
  if (!fs.isOpened()) throw InputError(path, "cannot open or parse");

  const auto k_key = FirstKey(fs, {"camera_matrix", "K1", "M1", "K", "cameraMatrix"});
  if (!k_key) throw InputError(path, "camera_matrix: missing (nor K1 / M1 / K)");
  const MatrixField k = ReadMatrix(fs[*k_key], path, *k_key);
  if (k.data.size() != 9 || (k.rows != 3 && k.rows != 1)) {
    throw InputError(path, *k_key + ": expected a 3x3 matrix, got " + std::to_string(k.rows) + "x" +
                               std::to_string(k.cols));
  }
  const auto& K = k.data;
  if (K[1] != 0 || K[3] != 0 || K[6] != 0 || K[7] != 0 || K[8] != 1) {
    throw InputError(path, *k_key + ": expected [[fx 0 cx] [0 fy cy] [0 0 1]] (no skew)");
  }

  CameraParams p;
  p.fx = K[0];
  p.cx = K[2];
  p.fy = K[4];
  p.cy = K[5];

  std::optional<DistortionModel> model;
  if (!fs["distortion_model"].empty()) {
    if (!fs["distortion_model"].isString()) {
      throw InputError(path, "distortion_model: must be a string");
    }
    model = ParseModel(static_cast<std::string>(fs["distortion_model"]), path);
  }
  const auto d_key =
      FirstKey(fs, {"distortion_coefficients", "D1", "D", "dist_coeffs", "distCoeffs"});
  if (d_key) {
    const MatrixField d = ReadMatrix(fs[*d_key], path, *d_key);
    if (d.rows != 1 && d.cols != 1 && !d.data.empty()) {
      throw InputError(path, *d_key + ": expected a vector, got " + std::to_string(d.rows) + "x" +
                                 std::to_string(d.cols));
    }
    p.coeffs = d.data;
  } else if (model && *model != DistortionModel::kNone) {
    throw InputError(path, "distortion_coefficients: missing");
  }
  if (!model) model = p.coeffs.empty() ? DistortionModel::kNone : DistortionModel::kPlumbBob;
  if (*model == DistortionModel::kPlumbBob && p.coeffs.empty()) model = DistortionModel::kNone;
  p.model = *model;

  ReadImageSize(fs, path, p, fallback_width, fallback_height);
  return Camera(p, path);
}

}  // namespace

Camera LoadCamera(const std::string& path, int fallback_width, int fallback_height) {
  if (!std::filesystem::exists(path)) throw InputError(path, "file not found");
  // OpenCV's parser lets other exceptions through on some malformed files (std::length_error
  // for an absurd length, found by fuzz/fuzz_calibration): each is this file's error.
  try {
    return ParseCamera(path, fallback_width, fallback_height);
  } catch (const InputError&) {
    throw;
  } catch (const cv::Exception& e) {
    throw InputError(path, std::string("cannot parse: ") + e.err);
  } catch (const std::exception& e) {
    throw InputError(path, std::string("cannot parse: ") + e.what());
  }
}

void SaveCamera(const Camera& camera, const std::string& path) {
  const CameraParams& p = camera.params();
  cv::FileStorage fs;
  try {
    fs.open(path, cv::FileStorage::WRITE);
  } catch (const cv::Exception& e) {
    throw InputError(path, std::string("cannot write: ") + e.err);
  }
  if (!fs.isOpened()) throw InputError(path, "cannot open for writing");
  fs << "image_width" << p.width << "image_height" << p.height;
  fs << "camera_matrix" << cv::Mat(cv::Matx33d(p.fx, 0, p.cx, 0, p.fy, p.cy, 0, 0, 1));
  // A pinhole camera is written as plumb_bob with zero coefficients: every reader of OpenCV
  // calibration files understands that, while an empty matrix trips some of them.
  const bool pinhole = p.model == DistortionModel::kNone;
  const std::vector<double> coeffs = pinhole ? std::vector<double>(5, 0.0) : p.coeffs;
  fs << "distortion_model" << (pinhole ? std::string("plumb_bob") : ToString(p.model));
  cv::Mat d(1, static_cast<int>(coeffs.size()), CV_64F);
  for (size_t i = 0; i < coeffs.size(); ++i) d.at<double>(0, static_cast<int>(i)) = coeffs[i];
  fs << "distortion_coefficients" << d;
}

}  // namespace endoscale
