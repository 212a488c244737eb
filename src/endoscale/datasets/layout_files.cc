#include "endoscale/datasets/layout_files.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <opencv2/core.hpp>
#include <sstream>

#include "endoscale/core/errors.h"

namespace endoscale::datasets_internal {

namespace fs = std::filesystem;

std::vector<fs::path> SubfoldersStartingWith(const fs::path& dir, const std::string& prefix) {
  std::vector<fs::path> out;
  if (!fs::is_directory(dir)) return out;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (entry.is_directory() && name.rfind(prefix, 0) == 0) out.push_back(entry.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

fs::path FirstFolder(const fs::path& dir, std::initializer_list<const char*> names) {
  for (const char* n : names) {
    if (fs::is_directory(dir / n)) return dir / n;
  }
  return {};
}

cv::Mat DepthFromPointMap(const cv::Mat& points, const std::string& source) {
  if (points.type() != CV_32FC3) {
    throw InputError(source, "expected a 3-channel float32 point map, got type " +
                                 std::to_string(points.type()));
  }
  std::vector<cv::Mat> channels;
  cv::split(points, channels);
  int best = 2;
  long long best_positive = -1;
  for (int c = 0; c < 3; ++c) {
    long long positive = 0;
    for (int v = 0; v < points.rows; ++v) {
      const float* p = channels[c].ptr<float>(v);
      for (int u = 0; u < points.cols; ++u) positive += std::isfinite(p[u]) && p[u] > 0;
    }
    if (positive > best_positive || (positive == best_positive && c == 2)) {
      best = c;
      best_positive = positive;
    }
  }
  cv::Mat depth = channels[best].clone();
  for (int v = 0; v < depth.rows; ++v) {
    float* d = depth.ptr<float>(v);
    for (int u = 0; u < depth.cols; ++u) {
      if (!std::isfinite(d[u]) || d[u] < 0) d[u] = 0;
    }
  }
  return depth;
}

CameraParams ReadHamlynIntrinsics(const std::string& path, int width, int height) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "file not found");
  std::stringstream text;
  text << in.rdbuf();
  std::string s = text.str();
  std::replace(s.begin(), s.end(), ',', ' ');
  std::istringstream numbers(s);
  std::vector<double> k;
  double v;
  while (numbers >> v) k.push_back(v);
  if (!numbers.eof()) throw InputError(path, "expected only numbers");
  if (k.size() != 9 && k.size() != 12) {
    throw InputError(path,
                     "expected a 3x3 or 3x4 matrix, got " + std::to_string(k.size()) + " numbers");
  }
  const int cols = k.size() == 9 ? 3 : 4;
  CameraParams p;
  p.width = width;
  p.height = height;
  p.fx = k[0];
  p.cx = k[2];
  p.fy = k[cols + 1];
  p.cy = k[cols + 2];
  p.Check(path);
  return p;
}

}  // namespace endoscale::datasets_internal
