#include "endoscale/eval/report.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>

#include "endoscale/core/calibration_io.h"
#include "endoscale/core/errors.h"
#include "endoscale/core/statistics.h"
#include "endoscale/io/files.h"
#include "endoscale/io/output_folder.h"

namespace endoscale {
namespace {

namespace fs = std::filesystem;

std::string Base64(const std::vector<uchar>& bytes) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  for (size_t i = 0; i < bytes.size(); i += 3) {
    const uint32_t n = (bytes[i] << 16) | (i + 1 < bytes.size() ? bytes[i + 1] << 8 : 0) |
                       (i + 2 < bytes.size() ? bytes[i + 2] : 0);
    out += kAlphabet[(n >> 18) & 63];
    out += kAlphabet[(n >> 12) & 63];
    out += i + 1 < bytes.size() ? kAlphabet[(n >> 6) & 63] : '=';
    out += i + 2 < bytes.size() ? kAlphabet[n & 63] : '=';
  }
  return out;
}

std::string PngDataUri(const cv::Mat& bgr, int width) {
  cv::Mat resized;
  const double s = static_cast<double>(width) / bgr.cols;
  cv::resize(bgr, resized,
             cv::Size(width, std::max(1, static_cast<int>(std::lround(bgr.rows * s)))), 0, 0,
             cv::INTER_AREA);
  std::vector<uchar> png;
  cv::imencode(".png", resized, png);
  return "data:image/png;base64," + Base64(png);
}

std::string Escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '<')
      out += "&lt;";
    else if (c == '>')
      out += "&gt;";
    else if (c == '&')
      out += "&amp;";
    else if (c == '"')
      out += "&quot;";
    else
      out += c;
  }
  return out;
}

std::string Num(double v, int digits = 3) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  return buf;
}

// Round tick values over [lo, hi]: multiples of 1, 2 or 5 x 10^k, about five of them (never a
// fractional tick on an axis of counts or frames: `integer`).
std::vector<double> NiceTicks(double lo, double hi, bool integer) {
  const double raw = (hi - lo) / 4;
  double step = std::pow(10.0, std::floor(std::log10(raw > 0 ? raw : 1)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * step >= raw) {
      step *= m;
      break;
    }
  }
  if (integer) step = std::max(1.0, std::round(step));
  std::vector<double> ticks;
  for (double t = std::ceil(lo / step - 1e-9) * step; t <= hi + 1e-9 * step; t += step) {
    ticks.push_back(std::abs(t) < 1e-12 * step ? 0 : t);
  }
  return ticks;
}

// Decimals that show ticks `step` apart exactly.
int TickDigits(const std::vector<double>& ticks) {
  if (ticks.size() < 2) return 0;
  const double step = ticks[1] - ticks[0];
  return std::max(0, static_cast<int>(std::ceil(-std::log10(step) - 1e-9)));
}

// A plot area of an SVG figure: data (x0..x1, y0..y1) onto pixels, with axes and ticks.
struct Plot {
  double x0, x1, y0, y1;
  bool integer_x = false, integer_y = false;  // counts and frame numbers: whole ticks
  double width = 560, height = 260, left = 64, right = 16, top = 28, bottom = 44;
  double X(double x) const { return left + (x - x0) / (x1 - x0) * (width - left - right); }
  double Y(double y) const {
    return height - bottom - (y - y0) / (y1 - y0) * (height - top - bottom);
  }

  std::string Open(const std::string& title, const std::string& xlabel,
                   const std::string& ylabel) const {
    std::ostringstream s;
    s << "<svg class=\"figure\" xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width
      << "\" height=\"" << height << "\" viewBox=\"0 0 " << width << " " << height << "\">"
      << "<text x=\"" << width / 2 << "\" y=\"18\" text-anchor=\"middle\" font-weight=\"bold\">"
      << Escape(title) << "</text>"
      << "<line x1=\"" << left << "\" y1=\"" << Y(y0) << "\" x2=\"" << width - right << "\" y2=\""
      << Y(y0) << "\" stroke=\"#333\"/>"
      << "<line x1=\"" << left << "\" y1=\"" << Y(y0) << "\" x2=\"" << left << "\" y2=\"" << top
      << "\" stroke=\"#333\"/>";
    const std::vector<double> xs = NiceTicks(x0, x1, integer_x), ys = NiceTicks(y0, y1, integer_y);
    for (double x : xs) {
      s << "<text x=\"" << X(x) << "\" y=\"" << Y(y0) + 16 << "\" text-anchor=\"middle\">"
        << Num(x, TickDigits(xs)) << "</text>";
    }
    for (double y : ys) {
      s << "<text x=\"" << left - 6 << "\" y=\"" << Y(y) + 4 << "\" text-anchor=\"end\">"
        << Num(y, TickDigits(ys)) << "</text>"
        << "<line x1=\"" << left << "\" y1=\"" << Y(y) << "\" x2=\"" << width - right << "\" y2=\""
        << Y(y) << "\" stroke=\"#ddd\"/>";
    }
    s << "<text x=\"" << (left + width - right) / 2 << "\" y=\"" << height - 8
      << "\" text-anchor=\"middle\">" << Escape(xlabel) << "</text>"
      << "<text x=\"12\" y=\"" << (top + height - bottom) / 2 << "\" text-anchor=\"middle\" "
      << "transform=\"rotate(-90 12 " << (top + height - bottom) / 2 << ")\">" << Escape(ylabel)
      << "</text>";
    return s.str();
  }
};

const char* kColours[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"};

struct Series {
  std::string name;
  std::vector<double> values;  // histogram: counts per bin; lines: y per x
  std::vector<double> xs;      // lines only
};

std::string Legend(const std::vector<Series>& series, const Plot& p) {
  std::ostringstream s;
  for (size_t i = 0; i < series.size(); ++i) {
    const double y = p.top + 6 + 16 * i;
    s << "<rect x=\"" << p.width - p.right - 170 << "\" y=\"" << y << "\" width=\"10\" "
      << "height=\"10\" fill=\"" << kColours[i % 6] << "\"/><text x=\"" << p.width - p.right - 155
      << "\" y=\"" << y + 9 << "\">" << Escape(series[i].name) << "</text>";
  }
  return s.str();
}

// Bars of each series side by side per bin over [lo, hi].
std::string SvgHistogram(const std::string& title, const std::string& xlabel, double lo, double hi,
                         const std::vector<Series>& series) {
  double top = 1;
  for (const auto& s : series)
    for (double v : s.values) top = std::max(top, v);
  Plot p{lo, hi, 0, top * 1.1};
  p.integer_y = true;
  std::ostringstream out;
  out << p.Open(title, xlabel, series.size() == 1 ? "pixels" : "frames");
  for (size_t k = 0; k < series.size(); ++k) {
    const size_t bins = series[k].values.size();
    const double bin = (hi - lo) / bins, bar = bin / series.size();
    for (size_t b = 0; b < bins; ++b) {
      const double x = lo + b * bin + k * bar, v = series[k].values[b];
      if (v <= 0) continue;
      out << "<rect x=\"" << p.X(x) << "\" y=\"" << p.Y(v) << "\" width=\""
          << std::max(1.0, p.X(x + bar) - p.X(x) - 0.5) << "\" height=\"" << p.Y(0) - p.Y(v)
          << "\" fill=\"" << kColours[k % 6] << "\"/>";
    }
  }
  out << Legend(series, p) << "</svg>";
  return out.str();
}

std::string SvgLines(const std::string& title, const std::string& xlabel, const std::string& ylabel,
                     const std::vector<Series>& series) {
  double x1 = 1, ylo = 1e300, yhi = -1e300;
  for (const auto& s : series) {
    for (double x : s.xs) x1 = std::max(x1, x);
    for (double y : s.values) {
      ylo = std::min(ylo, y);
      yhi = std::max(yhi, y);
    }
  }
  if (ylo > yhi) ylo = 0, yhi = 1;
  const double pad = std::max(0.05 * (yhi - ylo), 0.01);
  Plot p{0, x1, ylo - pad, yhi + pad};
  p.integer_x = true;
  std::ostringstream out;
  out << p.Open(title, xlabel, ylabel);
  for (size_t k = 0; k < series.size(); ++k) {
    out << "<polyline fill=\"none\" stroke-width=\"2\" stroke=\"" << kColours[k % 6]
        << "\" points=\"";
    for (size_t i = 0; i < series[k].xs.size(); ++i)
      out << p.X(series[k].xs[i]) << "," << p.Y(series[k].values[i]) << " ";
    out << "\"/>";
    for (size_t i = 0; i < series[k].xs.size(); ++i) {
      out << "<circle r=\"2.5\" cx=\"" << p.X(series[k].xs[i]) << "\" cy=\""
          << p.Y(series[k].values[i]) << "\" fill=\"" << kColours[k % 6] << "\"/>";
    }
  }
  out << Legend(series, p) << "</svg>";
  return out.str();
}

std::string Replace(std::string s, const std::string& suffix, const std::string& with) {
  if (EndsWith(s, suffix)) s.replace(s.size() - suffix.size(), suffix.size(), with);
  return s;
}

cv::Mat DepthColours(const cv::Mat& depth, double lo, double hi) {
  cv::Mat scaled(depth.size(), CV_8U);
  for (int v = 0; v < depth.rows; ++v) {
    for (int u = 0; u < depth.cols; ++u) {
      const float d = depth.at<float>(v, u);
      scaled.at<uchar>(v, u) =
          d > 0 ? cv::saturate_cast<uchar>(255 * (1 - (d - lo) / std::max(hi - lo, 1e-6))) : 0;
    }
  }
  cv::Mat colours;
  cv::applyColorMap(scaled, colours, cv::COLORMAP_TURBO);
  colours.setTo(cv::Scalar::all(0), depth <= 0);
  return colours;
}

// A colour bar under a figure: `colormap` from `lo` (left) to `hi` (right), as an image with the
// two ends labelled in `unit`.
std::string ColourBar(int colormap, double lo, double hi, bool reversed, const std::string& unit,
                      int width) {
  cv::Mat ramp(1, 256, CV_8U);
  for (int i = 0; i < 256; ++i) ramp.at<uchar>(0, i) = static_cast<uchar>(reversed ? 255 - i : i);
  cv::Mat bar;
  cv::applyColorMap(ramp, bar, colormap);
  cv::resize(bar, bar, cv::Size(256, 12), 0, 0, cv::INTER_NEAREST);
  const int digits = hi - lo < 1 ? 2 : 0;
  std::ostringstream s;
  s << "<div class=\"bar\" style=\"width:" << width << "px\"><img alt=\"colour bar\" src=\""
    << PngDataUri(bar, width) << "\"><span>" << Num(lo, digits) << " " << unit
    << "</span><span style=\"float:right\">" << Num(hi, digits) << " " << unit << "</span></div>";
  return s.str();
}

// The depth range both maps of a frame are drawn in: the 1st-99th percentiles of the known
// ground truth and prediction together, so that neither is clipped to the other's range.
std::pair<double, double> SharedDepthRange(const cv::Mat& gt, const cv::Mat& pred,
                                           double max_depth_mm) {
  std::vector<double> values;
  for (int v = 0; v < gt.rows; v += 2) {
    for (int u = 0; u < gt.cols; u += 2) {
      const float g = gt.at<float>(v, u), p = pred.at<float>(v, u);
      if (g > 0 && g <= max_depth_mm) values.push_back(g);
      if (p > 0) values.push_back(p);
    }
  }
  if (values.empty()) return {0, 1};
  const double lo = Quantile(values, 0.01), hi = Quantile(values, 0.99);
  return {lo, std::max(hi, lo + 1)};
}

// The point cloud of `pred` (mm) back-projected through `camera`, every `stride`-th pixel,
// positions as base64 float32 (x, y, z) and colours as base64 uint8 (r, g, b).
struct Cloud {
  std::string positions, colours;
  int points = 0;
};
Cloud PointCloud(const cv::Mat& pred, const cv::Mat& bgr, const Camera& camera, int stride) {
  const std::vector<Eigen::Vector2d>& rays = camera.NormalizedGrid(stride);
  std::vector<float> xyz;
  std::vector<uchar> rgb;
  size_t k = 0;
  for (int v = stride / 2; v < pred.rows; v += stride) {
    for (int u = stride / 2; u < pred.cols; u += stride, ++k) {
      const float z = pred.at<float>(v, u);
      if (!(z > 0) || k >= rays.size()) continue;
      xyz.insert(xyz.end(),
                 {static_cast<float>(rays[k].x() * z), static_cast<float>(rays[k].y() * z), z});
      const cv::Vec3b c = bgr.empty() ? cv::Vec3b(200, 200, 200) : bgr.at<cv::Vec3b>(v, u);
      rgb.insert(rgb.end(), {c[2], c[1], c[0]});
    }
  }
  Cloud cloud;
  cloud.points = static_cast<int>(rgb.size() / 3);
  const auto* bytes = reinterpret_cast<const uchar*>(xyz.data());
  cloud.positions = Base64(std::vector<uchar>(bytes, bytes + xyz.size() * sizeof(float)));
  cloud.colours = Base64(rgb);
  return cloud;
}

// An interactive view of `cloud` (drag to turn it, wheel to zoom) drawn by three.js, inlined
// from `three_js` so that the page needs no network; it marks the body data-3d-ok when it drew.
std::string ThreeView(const Cloud& cloud, const std::string& three_js, const std::string& title) {
  std::ostringstream s;
  s << "<h2>3D view</h2><p>" << Escape(title) << ": " << cloud.points
    << " points of the predicted depth, camera frame, mm (drag to turn, wheel to zoom).</p>"
    << "<canvas id=\"cloud\" width=\"640\" height=\"480\" style=\"border:1px solid #ccc\">"
    << "</canvas><script>" << three_js << "</script><script>(function(){"
    << "function b64(s){var b=atob(s),a=new Uint8Array(b.length);for(var i=0;i<b.length;++i)"
       "a[i]=b.charCodeAt(i);return a;}"
    << "var pos=new Float32Array(b64('" << cloud.positions << "').buffer);"
    << "var col=b64('" << cloud.colours << "');"
    << "var canvas=document.getElementById('cloud');"
       "var r=new THREE.WebGLRenderer({canvas:canvas,preserveDrawingBuffer:true});"
       "r.setClearColor(0x303030);var scene=new THREE.Scene();"
       "var g=new THREE.BufferGeometry();g.setAttribute('position',new "
       "THREE.BufferAttribute(pos,3));"
       "var c=new Float32Array(col.length);for(var i=0;i<col.length;++i)c[i]=col[i]/255;"
       "g.setAttribute('color',new THREE.BufferAttribute(c,3));g.computeBoundingSphere();"
       "var s=g.boundingSphere;var pts=new THREE.Points(g,new THREE.PointsMaterial("
       "{size:s.radius/70,vertexColors:THREE.VertexColors}));"
       "var pivot=new THREE.Group();pivot.position.copy(s.center);pts.position.sub(s.center);"
       "pivot.add(pts);scene.add(pivot);"
       "var cam=new THREE.PerspectiveCamera(50,canvas.width/canvas.height,1,1e5);"
       "cam.up.set(0,-1,0);var dist=s.radius*2.2;"
       "function place(){cam.position.set(s.center.x,s.center.y,s.center.z-dist);"
       "cam.lookAt(s.center);r.render(scene,cam);}place();"
       "var "
       "drag=null;canvas.addEventListener('mousedown',function(e){drag=[e.clientX,e.clientY];});"
       "window.addEventListener('mouseup',function(){drag=null;});"
       "canvas.addEventListener('mousemove',function(e){if(!drag)return;"
       "pivot.rotation.y+=(e.clientX-drag[0])*0.01;pivot.rotation.x+=(e.clientY-drag[1])*0.01;"
       "drag=[e.clientX,e.clientY];r.render(scene,cam);});"
       "canvas.addEventListener('wheel',function(e){e.preventDefault();"
       "dist*=e.deltaY>0?1.1:0.9;place();});"
       "var gl=r.getContext(),px=new Uint8Array(4*canvas.width*canvas.height);"
       "gl.readPixels(0,0,canvas.width,canvas.height,gl.RGBA,gl.UNSIGNED_BYTE,px);"
       "var lit=0;for(var i=0;i<px.length;i+=4)if(px[i]!=48||px[i+1]!=48||px[i+2]!=48)++lit;"
       "document.body.setAttribute('data-3d',pos.length/3+' points, '+lit+' pixels drawn');"
       "document.body.setAttribute('data-3d-ok',lit>100?'true':'false');})();</script>";
  return s.str();
}

struct FrameStats {
  std::string key, sequence;
  double abs_rel_metric = -1, abs_rel_median = -1, ratio = 0;
  std::optional<PoseSummary> pose;  // when both sides have records
};

// Per-frame pose errors, when the records of both sides have poses.
std::string PoseTable(const std::vector<FrameStats>& frames) {
  std::ostringstream s;
  int rows = 0;
  s << "<h2>Instrument pose per frame</h2><table><tr><th>frame</th><th>matched</th>"
       "<th>missed</th><th>angle (&deg;)</th><th>Ori X (&deg;)</th><th>Ori Y (&deg;)</th>"
       "<th>tip |dx| (mm)</th><th>|dy|</th><th>|dz|</th></tr>";
  for (const FrameStats& f : frames) {
    if (!f.pose || (f.pose->instruments == 0 && f.pose->missed == 0)) continue;
    const PoseSummary& p = *f.pose;
    ++rows;
    s << "<tr><td>" << Escape(f.key) << "</td><td>" << p.instruments << "</td><td>" << p.missed
      << "</td>";
    if (p.instruments > 0) {
      s << "<td>" << Num(p.angle, 2) << "</td><td>" << Num(p.ori_x, 2) << "</td><td>"
        << Num(p.ori_y, 2) << "</td><td>" << Num(p.tip_x, 2) << "</td><td>" << Num(p.tip_y, 2)
        << "</td><td>" << Num(p.tip_z, 2) << "</td></tr>";
    } else {
      s << "<td colspan=\"6\">no instrument matched</td></tr>";
    }
  }
  s << "</table>";
  return rows > 0 ? s.str() : std::string();
}

std::string ThreeViewOrNote(const Cloud& cloud, const std::string& frame,
                            const std::string& three_js_path) {
  if (cloud.points == 0) {
    return "<h2>3D view</h2><p>No frame with a metric depth and a camera.yaml beside its ground "
           "truth.</p>";
  }
  std::ifstream in(three_js_path, std::ios::binary);
  if (!in) {
    return "<h2>3D view</h2><p>Not drawn: three.js was not found at " + Escape(three_js_path) +
           " (Debian's libjs-three; scripts/install-deps.sh installs it).</p>";
  }
  std::string js((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return ThreeView(cloud, js, frame);
}

}  // namespace

void ReportOptions::Check() const {
  if (gallery_frames < 0) throw InputError("gallery_frames", "must be >= 0");
  if (gallery_width < 16) throw InputError("gallery_width", "must be >= 16");
  if (!(max_depth_mm > 0)) throw InputError("max_depth_mm", "must be positive");
  if (!(max_relative_error > 0)) throw InputError("max_relative_error", "must be positive");
}

std::string WriteReport(const std::vector<DepthPair>& pairs, const DepthEvaluation& e,
                        const std::string& dir, const ReportOptions& o) {
  o.Check();
  constexpr int kPixelBins = 40, kFrameBins = 20;
  std::vector<double> pixel_bins(kPixelBins, 0);
  std::vector<FrameStats> frames;
  const std::vector<size_t> gallery = [&] {
    std::vector<size_t> g;
    const size_t n = pairs.size(), k = std::min<size_t>(o.gallery_frames, n);
    for (size_t i = 0; i < k; ++i) g.push_back(k == 1 ? 0 : i * (n - 1) / (k - 1));
    return g;
  }();
  std::ostringstream gallery_html;
  Cloud cloud;  // of a frame from the middle of the run, for the 3D view
  std::string cloud_frame;
  DepthMetricsOptions metric_options;
  metric_options.max_depth_mm = o.max_depth_mm;
  DepthMetricsOptions median_options = metric_options;
  median_options.median_scaling = true;
  for (size_t i = 0; i < pairs.size(); ++i) {
    const DepthPair& pair = pairs[i];
    const cv::Mat pred = ReadImageFile(pair.pred_depth, cv::IMREAD_UNCHANGED);
    const cv::Mat gt = ReadImageFile(pair.gt_depth, cv::IMREAD_UNCHANGED);
    if (pred.type() != CV_32F || gt.type() != CV_32F || pred.size() != gt.size())
      throw InputError(pair.pred_depth, "expected float32 depth of its ground truth's size");
    FrameStats f;
    f.key = pair.key;
    const size_t slash = pair.key.rfind('/');
    f.sequence = slash == std::string::npos ? "frames" : pair.key.substr(0, slash);
    if (auto m = ComputeDepthMetrics(pred, gt, metric_options)) f.abs_rel_metric = m->abs_rel;
    if (auto m = ComputeDepthMetrics(pred, gt, median_options)) {
      f.abs_rel_median = m->abs_rel;
      f.ratio = m->ratio;
    }
    if (!pair.pred_record.empty() && !pair.gt_record.empty()) {
      f.pose = FramePoseErrors(pair);
    }
    cv::Mat error(gt.size(), CV_32F, cv::Scalar(0));
    for (int v = 0; v < gt.rows; ++v) {
      for (int u = 0; u < gt.cols; ++u) {
        const float g = gt.at<float>(v, u), p = pred.at<float>(v, u);
        if (!(g > 0 && g <= o.max_depth_mm)) continue;
        if (!(p > 0)) continue;
        const double r = std::abs(p - g) / g;
        error.at<float>(v, u) = static_cast<float>(r);
        pixel_bins[std::min<int>(kPixelBins - 1,
                                 static_cast<int>(r / o.max_relative_error * kPixelBins))] += 1;
      }
    }
    frames.push_back(f);
    if (std::find(gallery.begin(), gallery.end(), i) == gallery.end()) continue;
    gallery_html << "<div class=\"frame\"><h3>" << Escape(pair.key) << "</h3><p>metric Abs Rel "
                 << (f.abs_rel_metric >= 0 ? Num(f.abs_rel_metric) : std::string("-"))
                 << ", median-scaled " << (f.abs_rel_median >= 0 ? Num(f.abs_rel_median) : "-")
                 << ", scale ratio " << Num(f.ratio) << "</p><div class=\"row\">";
    auto figure = [&](const cv::Mat& bgr, const std::string& caption,
                      const std::string& below = "") {
      gallery_html << "<figure><img alt=\"" << Escape(caption) << "\" src=\""
                   << PngDataUri(bgr, o.gallery_width) << "\">" << below << "<figcaption>"
                   << Escape(caption) << "</figcaption></figure>";
    };
    const std::string image_path = Replace(pair.gt_depth, ".depth.tiff", ".png");
    cv::Mat image;
    if (fs::exists(image_path)) {
      image = ReadImageFile(image_path, cv::IMREAD_COLOR);
      figure(image, "image");
    }
    const auto [lo, hi] = SharedDepthRange(gt, pred, o.max_depth_mm);
    const std::string depth_bar =
        ColourBar(cv::COLORMAP_TURBO, lo, hi, /*reversed=*/true, "mm", o.gallery_width);
    figure(DepthColours(gt, lo, hi), "ground truth depth", depth_bar);
    figure(DepthColours(pred, lo, hi), "predicted depth (same colours)", depth_bar);
    cv::Mat error8;
    error.convertTo(error8, CV_8U, 255 / o.max_relative_error);
    cv::Mat error_colours;
    cv::applyColorMap(error8, error_colours, cv::COLORMAP_INFERNO);
    error_colours.setTo(cv::Scalar::all(0), gt <= 0);
    figure(error_colours, "|pred - gt| / gt",
           ColourBar(cv::COLORMAP_INFERNO, 0, o.max_relative_error, false, "", o.gallery_width));
    const fs::path camera_path = fs::path(pair.gt_depth).parent_path() / "camera.yaml";
    if (cloud.points == 0 && i >= pairs.size() / 2 && fs::exists(camera_path)) {
      cloud = PointCloud(pred, image, LoadCamera(camera_path.string()), 2);
      cloud_frame = pair.key;
    }
    const std::string overlay = Replace(pair.pred_depth, ".depth.tiff", ".overlay.png");
    if (fs::exists(overlay)) figure(ReadImageFile(overlay, cv::IMREAD_COLOR), "run's overlay");
    gallery_html << "</div></div>";
  }

  // Per-frame Abs Rel histograms and the ratio over time per sequence.
  double top = 0.05;
  for (const FrameStats& f : frames) top = std::max({top, f.abs_rel_metric, f.abs_rel_median});
  top = std::min(top * 1.05, 2.0);
  Series metric{"with the recovered scale", std::vector<double>(kFrameBins, 0), {}};
  Series median{"median-scaled", std::vector<double>(kFrameBins, 0), {}};
  std::map<std::string, Series> ratio_by_sequence;
  for (const FrameStats& f : frames) {
    auto bin = [&](double v) {
      return std::min(kFrameBins - 1, static_cast<int>(v / top * kFrameBins));
    };
    if (f.abs_rel_metric >= 0) metric.values[bin(f.abs_rel_metric)] += 1;
    if (f.abs_rel_median >= 0) median.values[bin(f.abs_rel_median)] += 1;
    Series& s = ratio_by_sequence[f.sequence];
    s.name = f.sequence;
    if (f.ratio > 0) {
      s.xs.push_back(static_cast<double>(s.xs.size() ? s.xs.back() + 1 : 0));
      s.values.push_back(f.ratio);
    }
  }
  std::vector<Series> ratios;
  for (auto& [name, s] : ratio_by_sequence) {
    if (ratios.size() < 6 && !s.values.empty()) ratios.push_back(s);
  }

  std::ostringstream html;
  html << "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>" << Escape(o.title)
       << "</title><style>body{font-family:sans-serif;margin:24px;color:#222}"
          "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:4px 8px;"
          "text-align:right}th:first-child,td:first-child{text-align:left}"
          ".row{display:flex;flex-wrap:wrap;gap:8px}figure{margin:0}figcaption{font-size:12px}"
          "svg text{font-size:12px}.figures{display:flex;flex-wrap:wrap;gap:16px}"
          ".bar{font-size:11px}.bar img{display:block}</style></head>"
          "<body><h1>"
       << Escape(o.title) << "</h1><p>" << pairs.size() << " frames; pixels with 0 &lt; gt &le; "
       << Num(o.max_depth_mm, 0) << " mm and a known prediction count; "
       << Num(100 * e.unknown_fraction, 2)
       << " % of the valid ground truth was left unknown.</p><table><tr><th></th><th>Abs Rel</th>"
          "<th>Sq Rel</th><th>RMSE (mm)</th><th>RMSE log</th><th>MAE (mm)</th><th>d&lt;1.25</th>"
          "<th>d&lt;1.25<sup>2</sup></th><th>d&lt;1.25<sup>3</sup></th><th>frames</th></tr>";
  auto row = [&](const char* name, const MetricsSummary& s) {
    html << "<tr><td>" << name << "</td><td>" << Num(s.mean.abs_rel) << "</td><td>"
         << Num(s.mean.sq_rel) << "</td><td>" << Num(s.mean.rmse) << "</td><td>"
         << Num(s.mean.rmse_log) << "</td><td>" << Num(s.mean.mae) << "</td><td>" << Num(s.mean.a1)
         << "</td><td>" << Num(s.mean.a2) << "</td><td>" << Num(s.mean.a3) << "</td><td>"
         << s.frames << "</td></tr>";
  };
  row("median-scaled", e.median_scaled);
  row("metric (recovered scale)", e.metric);
  html << "</table><p>Median-scaling ratio median(gt) / median(pred): " << Num(e.ratio_mean)
       << " &plusmn; " << Num(e.ratio_std) << ".";
  if (e.pose.instruments > 0) {
    html << " Instrument pose (" << e.pose.instruments << " matched, " << e.pose.missed
         << " missed): Ori X " << Num(e.pose.ori_x, 2) << "&deg;, Ori Y " << Num(e.pose.ori_y, 2)
         << "&deg;, tip " << Num(e.pose.tip_x, 2) << " / " << Num(e.pose.tip_y, 2) << " / "
         << Num(e.pose.tip_z, 2) << " mm.";
  }
  html << "</p><div class=\"figures\">"
       << SvgHistogram("Abs Rel per frame", "Abs Rel", 0, top, {metric, median})
       << SvgHistogram("Relative error per pixel (recovered scale)", "|pred - gt| / gt", 0,
                       o.max_relative_error, {Series{"pixels", pixel_bins, {}}})
       << SvgLines("Scale factor median(gt) / median(pred) over time", "frame", "ratio", ratios)
       << "</div>" << PoseTable(frames) << "<h2>Frames</h2>" << gallery_html.str()
       << ThreeViewOrNote(cloud, cloud_frame, o.three_js)
       << "<script>window.addEventListener('load',function(){var ok=true;"
          "document.querySelectorAll('img').forEach(function(i){ok=ok&&i.complete&&"
          "i.naturalWidth>0;});document.querySelectorAll('svg.figure').forEach(function(s){"
          "var b=s.getBBox();ok=ok&&b.width>0&&b.height>0;});"
          "document.body.setAttribute('data-figures',document.querySelectorAll('svg.figure')"
          ".length+' svg, '+document.images.length+' img');"
          "document.body.setAttribute('data-figures-ok',ok?'true':'false');});"
          "window.addEventListener('error',function(e){"
          "document.body.setAttribute('data-js-error',String(e.message));});</script>"
          "</body></html>\n";
  PrepareOutputFolder(dir, "eval", {}, o.overwrite);
  const std::string path = (fs::path(dir) / "report.html").string();
  WriteFileAtomic(path, html.str());
  return path;
}

}  // namespace endoscale
