#pragma once

#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

namespace endoscale {

// Reads an image with cv::imread `flags`. Throws InputError "<path>: ..." when the file does
// not exist or cannot be decoded as an image.
cv::Mat ReadImageFile(const std::string& path, int flags);

// Writes `content` to `path` atomically: to a temporary file beside it, then renamed, so that
// a crash never leaves a half-written file under its name. Throws InputError naming the path
// and the system's reason ("No space left on device") when it cannot, leaving no temporary
// file behind.
void WriteFileAtomic(const std::string& path, const std::string& content);

// A path in the system's temporary folder that no other process, and no other call in this one,
// is given: <temp>/<stem>_<process id>_<n><extension> with n counted per process. For scratch
// files that a tool writes and removes (an H.264 round trip), so that two runs at once do not
// write or remove each other's. Creates nothing; the caller removes what it writes.
std::string UniqueTemporaryPath(const std::string& stem, const std::string& extension);

// Whether a file name has an image extension this project reads as a frame (png, jpg, jpeg,
// bmp, tif, tiff; any case).
bool HasImageExtension(const std::string& path);

// Why a file of a frame folder is not a frame, judged by its name: "masks (.mask.png)",
// "instance maps (.instances.png)", "depth maps", "run's images" (what run and synth write
// beside frames) or "not images"; an empty string when it is a frame. The one rule of what in a
// folder is a frame, for run's folders and training's frame folders alike.
std::string FrameFileSkipReason(const std::string& name);

// Whether `s` ends with `suffix` ("x.mask.png", ".mask.png").
bool EndsWith(const std::string& s, const std::string& suffix);

// Every entry below the folder `root` that is not a folder (files, and links or special files
// that do not lead to a folder), at any depth, as paths under `root` (not resolved), in no set
// order. Folder links are followed, as a dataset merged from links to other
// datasets' sequences (scripts/merge_synth.py) needs: two links to one folder give its files
// under both names, but a link back up to a folder the walk is inside is not followed (no
// loop). Throws InputError naming `root` when it is not a folder or cannot be listed.
std::vector<std::string> FilesBelow(const std::string& root);

// Writes an image atomically (encoded by the extension of `path`).
void WriteImageAtomic(const std::string& path, const cv::Mat& image);

// A digest of a file's bytes, or of a folder's regular files (names and bytes, in name order;
// when `only_names` is not empty, only the files of those names that are there):
// "fnv1a64:<16 hex digits>". For telling whether an input changed between runs, not for
// security. Throws InputError when `path` does not exist or cannot be read.
std::string FileDigest(const std::string& path, const std::vector<std::string>& only_names = {});

}  // namespace endoscale
