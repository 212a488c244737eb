#include "endoscale/io/npy.h"

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <numeric>
#include <opencv2/core.hpp>
#include <regex>

#include "endoscale/core/errors.h"
#include "endoscale/io/files.h"

namespace endoscale {

void WriteNpy(const std::string& path, const std::vector<int64_t>& shape, const float* data) {
  int64_t count = 1;
  for (int64_t d : shape) count *= d;
  std::string dims;
  for (size_t i = 0; i < shape.size(); ++i) dims += std::to_string(shape[i]) + (i ? "," : ",");
  if (shape.size() > 1) dims.pop_back();  // (5,) for 1-D, (2,3) otherwise
  std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (" + dims + "), }";
  // Magic (6) + version (2) + length (2) + header + '\n', padded to a multiple of 64.
  const size_t unpadded = 10 + header.size() + 1;
  header.append((64 - unpadded % 64) % 64, ' ');
  header.push_back('\n');
  std::string bytes = "\x93NUMPY";
  bytes.push_back('\x01');
  bytes.push_back('\x00');
  const uint16_t len = static_cast<uint16_t>(header.size());
  bytes.push_back(static_cast<char>(len & 0xff));
  bytes.push_back(static_cast<char>(len >> 8));
  bytes += header;
  bytes.append(reinterpret_cast<const char*>(data), static_cast<size_t>(count) * sizeof(float));
  WriteFileAtomic(path, bytes);
}

void WriteNpy(const std::string& path, const cv::Mat& map) {
  ENDOSCALE_CHECK(map.depth() == CV_32F && map.dims == 2, "WriteNpy needs a 2-D CV_32F map");
  if (map.channels() == 1) {
    const cv::Mat c = map.isContinuous() ? map : map.clone();
    WriteNpy(path, {c.rows, c.cols}, c.ptr<float>());
    return;
  }
  std::vector<cv::Mat> planes;
  cv::split(map, planes);
  std::vector<float> data;
  data.reserve(map.total() * map.channels());
  for (const cv::Mat& p : planes) data.insert(data.end(), p.begin<float>(), p.end<float>());
  WriteNpy(path, {map.channels(), map.rows, map.cols}, data.data());
}

NpyArray ReadNpy(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot open the .npy file");
  const std::string bytes((std::istreambuf_iterator<char>(in)), {});
  if (bytes.size() < 10 || bytes.compare(0, 6, "\x93NUMPY") != 0) {
    throw InputError(path, "not a .npy file (no \\x93NUMPY magic)");
  }
  const int major = static_cast<uint8_t>(bytes[6]);
  size_t header_len = 0, offset = 0;
  if (major == 1) {
    header_len = static_cast<uint8_t>(bytes[8]) | (static_cast<uint8_t>(bytes[9]) << 8);
    offset = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) throw InputError(path, "truncated .npy header");
    uint32_t l;
    std::memcpy(&l, bytes.data() + 8, 4);
    header_len = l;
    offset = 12;
  } else {
    throw InputError(path, ".npy version " + std::to_string(major) + " is not supported");
  }
  if (bytes.size() < offset + header_len) throw InputError(path, "truncated .npy header");
  const std::string header = bytes.substr(offset, header_len);
  std::smatch m;
  if (!std::regex_search(header, m, std::regex("'descr':\\s*'([^']*)'"))) {
    throw InputError(path, ".npy header without descr");
  }
  const std::string descr = m[1];
  if (descr != "<f4" && descr != "<f8") {
    throw InputError(path, ".npy dtype " + descr + " (need float32 or float64)");
  }
  if (std::regex_search(header, std::regex("'fortran_order':\\s*True"))) {
    throw InputError(path, "Fortran-ordered .npy arrays are not supported");
  }
  if (!std::regex_search(header, m, std::regex("'shape':\\s*\\(([^)]*)\\)"))) {
    throw InputError(path, ".npy header without shape");
  }
  NpyArray a;
  const std::string dims = m[1];
  const std::regex number("\\d+");
  const size_t item = descr == "<f4" ? 4 : 8;
  const size_t body = offset + header_len;
  // The element count, bounded by the body's bytes as it is multiplied up: a header claiming
  // 10^10 elements (or an overflowing product) is refused before any allocation.
  const uint64_t max_count = (bytes.size() - body) / item;
  uint64_t count = 1;
  for (std::sregex_iterator it(dims.begin(), dims.end(), number), end; it != end; ++it) {
    const std::string digits = it->str();
    const uint64_t d = digits.size() > 18 ? max_count + 1 : std::stoull(digits);
    a.shape.push_back(static_cast<int64_t>(std::min<uint64_t>(d, INT64_MAX)));
    if (d != 0 && count > max_count / d)
      count = max_count + 1;  // beyond the body: stop here
    else
      count *= d;
  }
  if (count > max_count) {
    throw InputError(path,
                     ".npy body is truncated (the header's shape needs more bytes than the "
                     "file holds)");
  }
  a.data.resize(count);
  if (count == 0) return a;  // no body to copy (and memcpy must not get a null vector's data)
  if (item == 4) {
    std::memcpy(a.data.data(), bytes.data() + body, count * 4);
  } else {
    for (uint64_t i = 0; i < count; ++i) {
      double d;
      std::memcpy(&d, bytes.data() + body + 8 * i, 8);
      a.data[i] = static_cast<float>(d);
    }
  }
  return a;
}

cv::Mat NpyToMat(const NpyArray& array, const std::string& source) {
  std::vector<int64_t> s = array.shape;
  if (s.size() == 3 && s[0] == 1) s.erase(s.begin());
  if (s.size() != 2) throw InputError(source, "expected a 2-D array");
  if (s[0] < 1 || s[1] < 1 || s[0] > INT32_MAX || s[1] > INT32_MAX) {
    throw InputError(source, "a map of " + std::to_string(s[0]) + " x " + std::to_string(s[1]) +
                                 " pixels: each side must be at least 1");
  }
  return cv::Mat(static_cast<int>(s[0]), static_cast<int>(s[1]), CV_32F,
                 const_cast<float*>(array.data.data()))
      .clone();
}

}  // namespace endoscale
