#include "endoscale/io/files.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <vector>

#include "endoscale/core/errors.h"

namespace endoscale {

namespace {

constexpr uint64_t kFnvOffset = 14695981039346656037ULL, kFnvPrime = 1099511628211ULL;

void HashBytes(uint64_t& h, const char* data, size_t n) {
  for (size_t i = 0; i < n; ++i) {
    h ^= static_cast<unsigned char>(data[i]);
    h *= kFnvPrime;
  }
}

void HashFile(uint64_t& h, const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string(), "cannot be read");
  std::vector<char> buffer(1 << 16);
  while (in) {
    in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    HashBytes(h, buffer.data(), static_cast<size_t>(in.gcount()));
  }
}

}  // namespace

std::string FileDigest(const std::string& path, const std::vector<std::string>& only_names) {
  namespace fs = std::filesystem;
  if (!fs::exists(path)) throw InputError(path, "not found");
  uint64_t h = kFnvOffset;
  if (fs::is_directory(path)) {
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(path)) {
      const bool wanted =
          only_names.empty() || std::find(only_names.begin(), only_names.end(),
                                          e.path().filename().string()) != only_names.end();
      if (e.is_regular_file() && wanted) files.push_back(e.path());
    }
    std::sort(files.begin(), files.end());
    for (const fs::path& f : files) {
      const std::string name = f.filename().string();
      HashBytes(h, name.data(), name.size() + 1);  // with its terminating 0: names stay apart
      HashFile(h, f);
    }
  } else {
    HashFile(h, path);
  }
  char text[32];
  std::snprintf(text, sizeof(text), "fnv1a64:%016llx", static_cast<unsigned long long>(h));
  return text;
}

cv::Mat ReadImageFile(const std::string& path, int flags) {
  if (!std::filesystem::exists(path)) throw InputError(path, "file not found");
  if (std::filesystem::is_directory(path)) throw InputError(path, "is a directory, not an image");
  cv::Mat image;
  try {
    image = cv::imread(path, flags);
  } catch (const cv::Exception& e) {
    throw InputError(path, std::string("cannot decode: ") + e.err);
  }
  if (image.empty()) throw InputError(path, "cannot be read as an image");
  return image;
}

void WriteFileAtomic(const std::string& path, const std::string& content) {
  const std::string tmp = path + ".tmp";
  // A failed write leaves nothing behind: neither the partial temporary file nor, since it is
  // renamed only once complete, anything under the final name.
  const auto fail = [&](const std::string& what) {
    const std::string reason = errno ? std::string(" (") + std::strerror(errno) + ")" : "";
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw InputError(path, what + reason);
  };
  errno = 0;
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) fail("cannot open for writing");
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    out.close();
    if (out.fail()) fail("write failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    errno = 0;
    fail("cannot rename the temporary file: " + ec.message());
  }
}

std::string UniqueTemporaryPath(const std::string& stem, const std::string& extension) {
  static std::atomic<uint64_t> calls{0};
  const std::string name = stem + "_" + std::to_string(static_cast<long>(::getpid())) + "_" +
                           std::to_string(calls.fetch_add(1)) + extension;
  return (std::filesystem::temp_directory_path() / name).string();
}

bool HasImageExtension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".bmp" || ext == ".tif" ||
         ext == ".tiff";
}

void WriteImageAtomic(const std::string& path, const cv::Mat& image) {
  std::vector<uchar> bytes;
  const std::string ext = std::filesystem::path(path).extension().string();
  // Float TIFF barely compresses: stored raw, which writes fastest. (OpenCV's PNG default, zlib
  // level 1 with the RLE strategy, is already its fastest: setting a level drops the RLE.)
  std::vector<int> params;
  if (ext == ".tiff" || ext == ".tif") params = {cv::IMWRITE_TIFF_COMPRESSION, 1};
  try {
    if (!cv::imencode(ext, image, bytes, params)) throw InputError(path, "cannot encode image");
  } catch (const cv::Exception& e) {
    throw InputError(path, std::string("cannot encode image: ") + e.err);
  }
  WriteFileAtomic(path, std::string(bytes.begin(), bytes.end()));
}

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string FrameFileSkipReason(const std::string& name) {
  if (EndsWith(name, ".mask.png")) return "masks (.mask.png)";
  if (EndsWith(name, ".instances.png")) return "instance maps (.instances.png)";
  if (EndsWith(name, ".depth.tiff") || EndsWith(name, ".relative.tiff")) return "depth maps";
  if (EndsWith(name, ".depth.png") || EndsWith(name, ".overlay.png")) return "run's images";
  if (!HasImageExtension(name)) return "not images";
  return {};
}

std::vector<std::string> FilesBelow(const std::string& root) {
  namespace fs = std::filesystem;
  std::error_code error;
  if (!fs::is_directory(root, error)) throw InputError(root, "not a folder");
  // The real folders from root down to the one being walked: a link to one of them is a loop.
  std::vector<fs::path> ancestors{fs::canonical(root, error)};
  std::vector<std::string> files;
  fs::recursive_directory_iterator it(root, fs::directory_options::follow_directory_symlink, error);
  for (; !error && it != fs::recursive_directory_iterator(); it.increment(error)) {
    ancestors.resize(static_cast<size_t>(it.depth()) + 1);  // the folders walked out of are left
    std::error_code entry_error;
    if (it->is_directory(entry_error)) {
      fs::path real = fs::canonical(it->path(), entry_error);
      if (std::find(ancestors.begin(), ancestors.end(), real) != ancestors.end()) {
        it.disable_recursion_pending();
      } else {
        ancestors.push_back(std::move(real));
      }
    } else {
      files.push_back(it->path().string());
    }
  }
  if (error) throw InputError(root, "cannot list the folder: " + error.message());
  return files;
}

}  // namespace endoscale
