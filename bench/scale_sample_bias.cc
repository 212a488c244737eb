// Where along and across the shaft the depth network's relative depth agrees with the truth:
// the evidence behind the scale fit's sample set (ShaftSamplingOptions) and docs/results.md.
//
// For every frame of a split of a dataset in `endoscale synth`'s layout, the network's
// disparity D (320x256, fused with 480x384 unless --fuse-size none) gives each pixel a scale
// D * z_true. The frame's reference is the median scale over its tissue pixels (what the metric
// map must get right); a shaft pixel's bias is log(D z / reference). The shaft pixels (true
// labels) are binned by their distance to the shaft's silhouette (px), by the cosine between
// the surface normal and the viewing ray, by their distance behind the tip along the axis (mm),
// and by brightness (specular highlights), and the median bias and its spread are printed per
// bin, with the per-frame median over the whole shaft. Last, whether a frame's bias could be
// told from the map itself: its correlation, over the frames, with the map's own shaft-to-tissue
// log depth ratio (median log(1/D) over the shaft >= 2 px inside, less the same over the
// tissue), and how well that ratio follows the true one.
//
//   build/bench/scale_sample_bias DATASET [--split test] [--weights DIR] [--max-frames N]
//                                 [--fuse-size WxH|none]   (default 480x384)
#include <Eigen/Core>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "endoscale/core/calibration_io.h"
#include "endoscale/core/models.h"
#include "endoscale/core/statistics.h"
#include "endoscale/datasets/synth_layout.h"
#include "endoscale/depth/depth_estimator.h"
#include "endoscale/depth/relative_depth.h"
#include "endoscale/record/frame_record.h"

namespace {

using namespace endoscale;
namespace fs = std::filesystem;

struct Bin {
  std::string label;
  double lo, hi;
  std::vector<double> bias;
};

struct Binning {
  std::string name;
  std::vector<Bin> bins;
  void Add(double key, double bias) {
    for (Bin& b : bins) {
      if (key >= b.lo && key < b.hi) {
        b.bias.push_back(bias);
        return;
      }
    }
  }
};

double Correlation(const std::vector<double>& a, const std::vector<double>& b) {
  const double n = static_cast<double>(a.size());
  double ma = 0, mb = 0;
  for (size_t i = 0; i < a.size(); ++i) ma += a[i] / n, mb += b[i] / n;
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  return saa > 0 && sbb > 0 ? sab / std::sqrt(saa * sbb) : 0;
}

double StandardDeviation(const std::vector<double>& a) {
  double m = 0, s = 0;
  for (double x : a) m += x / static_cast<double>(a.size());
  for (double x : a) s += (x - m) * (x - m) / static_cast<double>(a.size());
  return std::sqrt(s);
}

Binning MakeBinning(const std::string& name, const std::vector<double>& edges, const char* unit) {
  Binning b{name, {}};
  for (size_t i = 0; i + 1 < edges.size(); ++i) {
    char label[64];
    if (std::isinf(edges[i + 1])) {
      std::snprintf(label, sizeof(label), ">= %g %s", edges[i], unit);
    } else {
      std::snprintf(label, sizeof(label), "%g-%g %s", edges[i], edges[i + 1], unit);
    }
    b.bins.push_back({label, edges[i], edges[i + 1], {}});
  }
  return b;
}

void Print(const Binning& b) {
  std::printf("\n| %s | pixels | median bias (%%) | 25-75 %% range (%%) |\n|---|---:|---:|---:|\n",
              b.name.c_str());
  for (const Bin& bin : b.bins) {
    if (bin.bias.size() < 20) {
      std::printf("| %s | %zu | - | - |\n", bin.label.c_str(), bin.bias.size());
      continue;
    }
    std::printf("| %s | %zu | %+.2f | %.2f .. %.2f |\n", bin.label.c_str(), bin.bias.size(),
                100 * (std::exp(Median(bin.bias)) - 1),
                100 * (std::exp(Quantile(bin.bias, 0.25)) - 1),
                100 * (std::exp(Quantile(bin.bias, 0.75)) - 1));
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr,
                 "usage: scale_sample_bias DATASET [--split test] [--weights DIR] "
                 "[--max-frames N]\n");
    return 2;
  }
  const std::string data = argv[1];
  std::string split = "test", weights = ShippedDepthWeights();
  int max_frames = 0;
  cv::Size fuse_size(480, 384);
  for (int i = 2; i + 1 < argc; ++i) {
    if (!std::strcmp(argv[i], "--split"))
      split = argv[++i];
    else if (!std::strcmp(argv[i], "--weights"))
      weights = argv[++i];
    else if (!std::strcmp(argv[i], "--max-frames"))
      max_frames = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--fuse-size")) {
      const std::string v = argv[++i];
      int w = 0, h = 0;
      fuse_size =
          v == "none" || std::sscanf(v.c_str(), "%dx%d", &w, &h) != 2 ? cv::Size() : cv::Size(w, h);
    }
  }
  const auto model = LoadRelativeDepthModel(weights, {});
  DepthEstimatorOptions depth_options;
  depth_options.fuse_size = fuse_size;

  const double inf = std::numeric_limits<double>::infinity();
  Binning edge = MakeBinning("distance to the silhouette", {0, 1, 2, 3, 5, 8, 12, inf}, "px");
  Binning facing = MakeBinning("cos(normal, ray)", {0, 0.2, 0.4, 0.6, 0.8, 1.01}, "");
  Binning axial = MakeBinning("behind the tip", {-inf, 0, 3, 6, 10, 20, 40, inf}, "mm");
  Binning bright = MakeBinning("brightness (max channel)", {0, 128, 200, 230, 250, 256}, "");
  // Candidate sample sets, each a rule on (distance to the silhouette px, brightness, mm behind
  // the tip): what a frame's scale would be off by if it were fitted on that set alone.
  struct Rule {
    const char* name;
    double min_edge_px, max_brightness, min_behind_tip_mm;
    std::vector<double> frame_bias;
  };
  std::vector<Rule> rules = {
      {"every shaft pixel", 0, 256, -1e9, {}},
      {">= 2 px inside (the default: erode 2 px)", 2, 256, -1e9, {}},
      {">= 2 px inside, below 200 grey", 2, 200, -1e9, {}},
      {">= 2 px inside, >= 5 mm behind the tip", 2, 256, 5, {}},
      {">= 2 px inside, below 200 grey, >= 5 mm behind the tip", 2, 200, 5, {}},
      {">= 4 px inside", 4, 256, -1e9, {}},
  };
  // Per frame with a default-rule bias: that bias, the map's shaft-to-tissue log depth ratio and
  // the true one.
  std::vector<double> frame_bias, map_ratio, true_ratio;
  int frames = 0;
  for (const std::string& sequence : ReadSplit(data, split)) {
    const fs::path dir = fs::path(data) / sequence;
    const Camera camera = LoadCamera((dir / "camera.yaml").string());
    const std::vector<Eigen::Vector2d>& rays = camera.NormalizedGrid(1);
    for (const std::string& stem : SequenceFrameStems(dir.string())) {
      if (max_frames > 0 && frames >= max_frames) break;
      const cv::Mat image = cv::imread((dir / (stem + ".png")).string(), cv::IMREAD_COLOR);
      const cv::Mat depth =
          cv::imread((dir / (stem + ".depth.tiff")).string(), cv::IMREAD_UNCHANGED);
      const cv::Mat labels =
          cv::imread((dir / (stem + ".mask.png")).string(), cv::IMREAD_UNCHANGED);
      const cv::Mat instances =
          cv::imread((dir / (stem + ".instances.png")).string(), cv::IMREAD_UNCHANGED);
      const FrameTruthRecord truth = ReadFrameTruthRecord((dir / (stem + ".json")).string());
      const cv::Mat disparity = EstimateRelativeDepth(*model, image, depth_options).values;

      std::vector<double> tissue, tissue_map_log, tissue_true_log;
      for (int v = 0; v < depth.rows; v += 2) {
        for (int u = 0; u < depth.cols; u += 2) {
          const float z = depth.at<float>(v, u), d = disparity.at<float>(v, u);
          if (labels.at<uint8_t>(v, u) == 0 && z > 0 && d > 0) {
            tissue.push_back(std::log(d * z));
            tissue_map_log.push_back(-std::log(d));
            tissue_true_log.push_back(std::log(z));
          }
        }
      }
      if (tissue.size() < 100) continue;
      const double reference = Median(tissue);
      ++frames;
      std::vector<std::vector<double>> rule_bias(rules.size());
      std::vector<double> shaft_map_log, shaft_true_log;  // the default rule's pixels
      for (const TrueInstrumentRecord& instrument : truth.instruments) {
        const int id = instrument.id.value_or(0);
        const Eigen::Vector3d& tip_cam = instrument.tip_mm;
        const Eigen::Vector3d axis_cam = instrument.axis_direction.normalized();
        cv::Mat shaft = (labels == 1) & (instances == id + 1);
        if (cv::countNonZero(shaft) < 50) continue;
        cv::Mat padded;  // the image border is no silhouette: the shaft goes on outside
        cv::copyMakeBorder(shaft, padded, 1, 1, 1, 1, cv::BORDER_REPLICATE);
        cv::Mat distance;
        cv::distanceTransform(padded, distance, cv::DIST_L2, cv::DIST_MASK_PRECISE);
        for (int v = 0; v < shaft.rows; ++v) {
          for (int u = 0; u < shaft.cols; ++u) {
            if (!shaft.at<uint8_t>(v, u)) continue;
            const float z = depth.at<float>(v, u), d = disparity.at<float>(v, u);
            if (!(z > 0 && d > 0)) continue;
            const double bias = std::log(d * z) - reference;
            const Eigen::Vector2d& xy = rays[static_cast<size_t>(v) * shaft.cols + u];
            const Eigen::Vector3d ray_cam(xy.x(), xy.y(), 1);
            const Eigen::Vector3d p_cam = z * ray_cam;
            const double s = (p_cam - tip_cam).dot(axis_cam);
            const Eigen::Vector3d radial = (p_cam - tip_cam) - s * axis_cam;
            const double cos_facing = std::abs(radial.normalized().dot(-ray_cam.normalized()));
            const double dist_px = distance.at<float>(v + 1, u + 1) - 0.5;
            const cv::Vec3b bgr = image.at<cv::Vec3b>(v, u);
            const double brightness = std::max({bgr[0], bgr[1], bgr[2]});
            edge.Add(dist_px, bias);
            facing.Add(cos_facing, bias);
            axial.Add(s, bias);
            bright.Add(brightness, bias);
            for (size_t r = 0; r < rules.size(); ++r) {
              if (dist_px >= rules[r].min_edge_px && brightness < rules[r].max_brightness &&
                  s >= rules[r].min_behind_tip_mm) {
                rule_bias[r].push_back(bias);
              }
            }
            if (dist_px >= 2) {
              shaft_map_log.push_back(-std::log(d));
              shaft_true_log.push_back(std::log(z));
            }
          }
        }
      }
      for (size_t r = 0; r < rules.size(); ++r) {
        if (rule_bias[r].size() >= 20) rules[r].frame_bias.push_back(Median(rule_bias[r]));
      }
      if (rule_bias[1].size() >= 20) {
        frame_bias.push_back(Median(rule_bias[1]));
        map_ratio.push_back(Median(shaft_map_log) - Median(tissue_map_log));
        true_ratio.push_back(Median(shaft_true_log) - Median(tissue_true_log));
      }
    }
  }
  std::printf("scale_sample_bias: %s split '%s', %d frames, weights %s, 320x256%s\n", data.c_str(),
              split.c_str(), frames, weights.c_str(),
              fuse_size.area() > 0 ? (" fused with " + std::to_string(fuse_size.width) + "x" +
                                      std::to_string(fuse_size.height))
                                         .c_str()
                                   : " only");
  std::printf("bias = log(D z / median over the frame's tissue of D z), shown as %% (exp - 1)\n");
  Print(edge);
  Print(facing);
  Print(axial);
  Print(bright);
  std::printf(
      "\n| sample set | frames | median bias (%%) | median abs bias (%%) | 90 %% abs bias (%%) |\n"
      "|---|---:|---:|---:|---:|\n");
  for (const Rule& r : rules) {
    if (r.frame_bias.empty()) continue;
    std::vector<double> abs_b;
    for (double x : r.frame_bias) abs_b.push_back(std::abs(x));
    std::printf("| %s | %zu | %+.2f | %.2f | %.2f |\n", r.name, r.frame_bias.size(),
                100 * (std::exp(Median(r.frame_bias)) - 1), 100 * Median(abs_b),
                100 * Quantile(abs_b, 0.9));
  }
  if (frame_bias.size() >= 3) {
    std::vector<double> error;
    for (size_t i = 0; i < map_ratio.size(); ++i) error.push_back(map_ratio[i] - true_ratio[i]);
    std::printf(
        "\nCan the map tell its own bias? Over %zu frames (>= 2 px inside): the frame's bias "
        "against the map's shaft-to-tissue log depth ratio, correlation %+.3f; the map's ratio "
        "against the true one, correlation %+.3f (standard deviations: true %.3f, map %.3f, "
        "their difference %.3f)\n",
        frame_bias.size(), Correlation(frame_bias, map_ratio), Correlation(map_ratio, true_ratio),
        StandardDeviation(true_ratio), StandardDeviation(map_ratio), StandardDeviation(error));
  }
  return 0;
}
