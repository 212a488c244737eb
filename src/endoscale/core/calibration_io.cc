#include "endoscale/core/calibration_io.h"

#include <poll.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <optional>
#include <sstream>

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
  if (int64_t{m.rows} * m.cols != static_cast<int64_t>(m.data.size())) {  // no int overflow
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
  // Checked before the cast: an infinite or huge value does not fit an int (found by
  // fuzz/fuzz_calibration: "image_width: .inf").
  if (!(v > 0) || !std::isfinite(v) || v != std::floor(v) || v > 1 << 20) {
    throw InputError(
        path, key + ": must be a positive integer of at most 1048576, got " + std::to_string(v));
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
  const auto side = [](double v) { return v > 0 && v <= 1 << 20 && v == std::floor(v); };
  if (size.data.size() != 2 || !side(size.data[0]) || !side(size.data[1])) {
    throw InputError(path, "image_size: expected two positive integers of at most 1048576");
  }
  // Writers disagree on the order (cv::Size is width, height; SCARED writes height, width).
  const double a = size.data[0], b = size.data[1];
  const double off_wh = std::abs(p.cx - a / 2) + std::abs(p.cy - b / 2);
  const double off_hw = std::abs(p.cx - b / 2) + std::abs(p.cy - a / 2);
  p.width = static_cast<int>(off_wh <= off_hw ? a : b);
  p.height = static_cast<int>(off_wh <= off_hw ? b : a);
}

// The file parsed by cv::FileStorage. OpenCV's YAML reader wants a "%YAML" directive, which
// ROS camera_info files lack: it is given one.
cv::FileStorage ParseStorage(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  const std::string content = text.str();
  cv::FileStorage fs;
  if ((ext == ".yaml" || ext == ".yml") && content.rfind("%YAML", 0) != 0) {
    fs.open("%YAML:1.0\n---\n" + content,
            cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
  } else {
    fs.open(path, cv::FileStorage::READ);
  }
  return fs;
}

Camera ParseCamera(const std::string& path, int fallback_width, int fallback_height) {
  cv::FileStorage fs = ParseStorage(path);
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

// ParseCamera, with OpenCV's other exceptions as this file's InputError (it lets a
// std::length_error through on some malformed files: fuzz/fuzz_calibration).
CameraParams ParseParams(const std::string& path, int fallback_width, int fallback_height) {
  if (!std::filesystem::exists(path)) throw InputError(path, "file not found");
  try {
    return ParseCamera(path, fallback_width, fallback_height).params();
  } catch (const InputError&) {
    throw;
  } catch (const cv::Exception& e) {
    throw InputError(path, std::string("cannot parse: ") + e.err);
  } catch (const std::exception& e) {
    throw InputError(path, std::string("cannot parse: ") + e.what());
  }
}

// How long the parser may take over a calibration file (it takes milliseconds).
constexpr int kParseDeadlineMs = 5000;

// The parameters as the child sends them: "ok" and the numbers, or "error" and the message.
std::string EncodeParams(const CameraParams& p) {
  std::ostringstream out;
  out.precision(17);
  out << "ok " << p.width << " " << p.height << " " << p.fx << " " << p.fy << " " << p.cx << " "
      << p.cy << " " << static_cast<int>(p.model) << " " << p.coeffs.size();
  for (double c : p.coeffs) out << " " << c;
  return out.str();
}

CameraParams DecodeParams(const std::string& text, const std::string& path) {
  std::istringstream in(text);
  std::string tag;
  in >> tag;
  if (tag == "error") {
    std::string message;
    std::getline(in >> std::ws, message, '\0');
    throw InputError(message);
  }
  CameraParams p;
  int model = 0;
  size_t n = 0;
  in >> p.width >> p.height >> p.fx >> p.fy >> p.cx >> p.cy >> model >> n;
  if (tag != "ok" || !in || n > 16)
    throw InputError(path, "cannot parse: the parser crashed on it");
  p.model = static_cast<DistortionModel>(model);
  p.coeffs.resize(n);
  for (double& c : p.coeffs) in >> c;
  if (!in) throw InputError(path, "cannot parse: the parser crashed on it");
  return p;
}

// The file parsed in a child process, which is killed when it does not answer within
// kParseDeadlineMs: OpenCV 4.6's YAML parser loops forever on some malformed files (fuzz/
// fuzz_calibration found " ---x\n:r\n -"), and a calibration must fail, not hang the tool; a
// process, unlike a thread, can be stopped. Where no process can be made, it is parsed here.
CameraParams ParseIsolated(const std::string& path, int fallback_width, int fallback_height) {
  int fds[2];
  if (pipe(fds) != 0) return ParseParams(path, fallback_width, fallback_height);
  const pid_t pid = fork();
  if (pid < 0) {
    close(fds[0]);
    close(fds[1]);
    return ParseParams(path, fallback_width, fallback_height);
  }
  if (pid == 0) {  // the child: parse, answer, and leave without running the parent's exit code
    close(fds[0]);
    std::string answer;
    try {
      answer = EncodeParams(ParseParams(path, fallback_width, fallback_height));
    } catch (const std::exception& e) {
      answer = std::string("error ") + e.what();
    }
    for (size_t done = 0; done < answer.size();) {
      const ssize_t w = write(fds[1], answer.data() + done, answer.size() - done);
      if (w <= 0) break;
      done += static_cast<size_t>(w);
    }
    _exit(0);
  }
  close(fds[1]);
  std::string answer;
  bool finished = false;
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::milliseconds(kParseDeadlineMs);
  while (true) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) break;
    pollfd p{fds[0], POLLIN, 0};
    const int ready = poll(&p, 1, static_cast<int>(left.count()));
    if (ready < 0 && errno == EINTR) continue;
    if (ready <= 0) break;
    char buffer[4096];
    const ssize_t r = read(fds[0], buffer, sizeof(buffer));
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) {  // the child closed its end: it answered, or died
      finished = true;
      break;
    }
    answer.append(buffer, static_cast<size_t>(r));
  }
  close(fds[0]);
  if (!finished) kill(pid, SIGKILL);
  while (waitpid(pid, nullptr, 0) < 0 && errno == EINTR) {
  }
  if (!finished) {
    throw InputError(path, "cannot parse: the parser did not finish in " +
                               std::to_string(kParseDeadlineMs / 1000) +
                               " s (a malformed file: check its YAML / JSON syntax)");
  }
  return DecodeParams(answer, path);
}

}  // namespace

CameraParams ParseCameraInProcess(const std::string& path, int fallback_width,
                                  int fallback_height) {
  return ParseParams(path, fallback_width, fallback_height);
}

Camera LoadCamera(const std::string& path, int fallback_width, int fallback_height) {
  if (!std::filesystem::exists(path)) throw InputError(path, "file not found");
  return Camera(ParseIsolated(path, fallback_width, fallback_height), path);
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
