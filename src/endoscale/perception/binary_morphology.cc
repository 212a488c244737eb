#include "endoscale/perception/binary_morphology.h"

#include <array>
#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

// A mask packed 64 pixels to a word: bit b of word j of row v is pixel (64 j + b, v).
struct BitMask {
  int rows = 0, cols = 0, words = 0;
  std::vector<uint64_t> bits;
  uint64_t* Row(int v) { return bits.data() + static_cast<size_t>(v) * words; }
  const uint64_t* Row(int v) const { return bits.data() + static_cast<size_t>(v) * words; }
};

BitMask Allocate(int rows, int cols) {
  BitMask m;
  m.rows = rows;
  m.cols = cols;
  m.words = (cols + 63) / 64;
  m.bits.assign(static_cast<size_t>(rows) * m.words, 0);
  return m;
}

// One byte per pixel, 8 at a time: a byte's high bit is set when the byte is non-zero, then
// the eight high bits are gathered into one byte by a multiplication.
uint64_t PackEight(const uint8_t* p) {
  uint64_t v;
  std::memcpy(&v, p, 8);
  constexpr uint64_t kLow7 = 0x7F7F7F7F7F7F7F7FULL, kHigh = 0x8080808080808080ULL;
  const uint64_t nonzero = (((v & kLow7) + kLow7) | v) & kHigh;
  return ((nonzero >> 7) * 0x0102040810204080ULL) >> 56;
}

// Each word is gathered in a register and stored once: or-ing into memory eight times a word
// made packing and unpacking cost as much as a dilation.
BitMask Pack(const cv::Mat& mask) {
  BitMask m = Allocate(mask.rows, mask.cols);
  const int full_words = m.cols / 64;
  for (int v = 0; v < m.rows; ++v) {
    const uint8_t* p = mask.ptr<uint8_t>(v);
    uint64_t* row = m.Row(v);
    for (int j = 0; j < full_words; ++j) {
      uint64_t word = 0;
      for (int k = 0; k < 8; ++k) word |= PackEight(p + 64 * j + 8 * k) << (8 * k);
      row[j] = word;
    }
    for (int u = 64 * full_words; u < m.cols; ++u) {
      row[u / 64] |= static_cast<uint64_t>(p[u] != 0) << (u % 64);
    }
  }
  return m;
}

void Unpack(const BitMask& m, cv::Mat& out) {
  // Byte k of kSpread[b] is 255 when bit k of b is set.
  static const auto kSpread = [] {
    std::array<uint64_t, 256> table{};
    for (int b = 0; b < 256; ++b) {
      for (int k = 0; k < 8; ++k) {
        if (b & (1 << k)) table[b] |= 0xFFULL << (8 * k);
      }
    }
    return table;
  }();
  out.create(m.rows, m.cols, CV_8U);
  const int full_words = m.cols / 64;
  for (int v = 0; v < m.rows; ++v) {
    const uint64_t* row = m.Row(v);
    uint8_t* o = out.ptr<uint8_t>(v);
    for (int j = 0; j < full_words; ++j) {
      const uint64_t word = row[j];
      for (int k = 0; k < 8; ++k) {
        const uint64_t spread = kSpread[(word >> (8 * k)) & 0xFF];
        std::memcpy(o + 64 * j + 8 * k, &spread, 8);
      }
    }
    for (int u = 64 * full_words; u < m.cols; ++u) o[u] = ((row[u / 64] >> (u % 64)) & 1) ? 255 : 0;
  }
}

// Bits beyond the last column, which a complement sets: they stand for outside pixels.
void ClearPadding(BitMask& m) {
  const int used = m.cols % 64;
  if (used == 0) return;
  const uint64_t keep = (1ULL << used) - 1;
  for (int v = 0; v < m.rows; ++v) m.Row(v)[m.words - 1] &= keep;
}

void Complement(BitMask& m) {
  for (uint64_t& w : m.bits) w = ~w;
  ClearPadding(m);
}

// The half-width of each row dy = -r..r of OpenCV's elliptic element, -1 for an empty row.
std::vector<int> DiscHalfWidths(int radius) {
  const cv::Mat disc =
      cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1));
  std::vector<int> half_width(2 * radius + 1, -1);
  for (int y = 0; y <= 2 * radius; ++y) {
    for (int x = 0; x <= 2 * radius; ++x) {
      if (disc.at<uint8_t>(y, x)) {
        half_width[y] = radius - x;  // the element is symmetric about its centre
        break;
      }
    }
  }
  return half_width;
}

// Pixel u set in `out` when pixel u - s (toward_higher) or u + s is set in `in`; 0 < s < 64.
void OrShifted(const uint64_t* in, uint64_t* out, int words, int s) {
  for (int j = 0; j < words; ++j) {
    const uint64_t from_lower = (in[j] << s) | (j > 0 ? in[j - 1] >> (64 - s) : 0);
    const uint64_t from_higher = (in[j] >> s) | (j + 1 < words ? in[j + 1] << (64 - s) : 0);
    out[j] |= from_lower | from_higher;
  }
}

BitMask Dilate(const BitMask& m, int radius) {
  const std::vector<int> half_width = DiscHalfWidths(radius);
  int widest = 0;
  for (int w : half_width) widest = std::max(widest, w);
  // Shifts of 64 or more would need a word step; no morphology here comes near it.
  ENDOSCALE_CHECK(widest < 64, "DilateDisk: radius " << radius << " too large");
  // horizontal[w]: the mask dilated along its rows by [-w, w].
  std::vector<BitMask> horizontal(widest + 1);
  horizontal[0] = m;
  for (int w = 1; w <= widest; ++w) {
    horizontal[w] = horizontal[w - 1];
    for (int v = 0; v < m.rows; ++v) OrShifted(m.Row(v), horizontal[w].Row(v), m.words, w);
  }
  BitMask out = Allocate(m.rows, m.cols);
  for (int v = 0; v < m.rows; ++v) {
    uint64_t* o = out.Row(v);
    for (int dy = -radius; dy <= radius; ++dy) {
      const int w = half_width[dy + radius];
      if (w < 0 || v + dy < 0 || v + dy >= m.rows) continue;  // outside: neutral
      const uint64_t* h = horizontal[w].Row(v + dy);
      for (int j = 0; j < m.words; ++j) o[j] |= h[j];
    }
  }
  ClearPadding(out);
  return out;
}

BitMask Erode(BitMask m, int radius) {
  Complement(m);
  m = Dilate(m, radius);
  Complement(m);
  return m;
}

BitMask PackChecked(const cv::Mat& mask, std::initializer_list<int> radii, const char* what) {
  if (mask.empty() || mask.type() != CV_8U) {
    throw InputError("mask", std::string(what) + " needs a non-empty CV_8U mask");
  }
  for (int radius : radii) {
    if (radius < 0) {
      throw InputError("radius",
                       std::string(what) + ": must be >= 0, got " + std::to_string(radius));
    }
  }
  return Pack(mask);
}

BitMask Open(BitMask m, int radius) {
  return radius == 0 ? m : Dilate(Erode(std::move(m), radius), radius);
}

BitMask Close(BitMask m, int radius) { return radius == 0 ? m : Erode(Dilate(m, radius), radius); }

cv::Mat ToMat(const BitMask& m) {
  cv::Mat out;
  Unpack(m, out);
  return out;
}

}  // namespace

cv::Mat DilateDisk(const cv::Mat& mask, int radius) {
  BitMask m = PackChecked(mask, {radius}, "DilateDisk");
  return ToMat(radius == 0 ? m : Dilate(m, radius));
}

cv::Mat ErodeDisk(const cv::Mat& mask, int radius) {
  BitMask m = PackChecked(mask, {radius}, "ErodeDisk");
  return ToMat(radius == 0 ? m : Erode(std::move(m), radius));
}

cv::Mat OpenDisk(const cv::Mat& mask, int radius) {
  return ToMat(Open(PackChecked(mask, {radius}, "OpenDisk"), radius));
}

cv::Mat CloseDisk(const cv::Mat& mask, int radius) {
  return ToMat(Close(PackChecked(mask, {radius}, "CloseDisk"), radius));
}

void OpenThenCloseDisk(cv::Mat& mask, int open_radius, int close_radius) {
  const BitMask m = PackChecked(mask, {open_radius, close_radius}, "OpenThenCloseDisk");
  Unpack(Close(Open(m, open_radius), close_radius), mask);
}

}  // namespace endoscale
