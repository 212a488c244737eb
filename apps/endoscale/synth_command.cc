#include <unistd.h>

#include <CLI/CLI.hpp>
#include <filesystem>
#include <iostream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>

#include "cli_vocabulary.h"
#include "commands.h"
#include "endoscale/core/errors.h"
#include "endoscale/core/progress.h"
#include "endoscale/depth/depth_estimator.h"
#include "endoscale/io/files.h"
#include "endoscale/run/frame_outputs.h"
#include "endoscale/synth/synth_dataset.h"

namespace endoscale::app {
namespace {

struct SynthArgs {
  SynthDatasetOptions dataset;
  std::string size = "640x512";
  std::string distortion = "random";
  std::string camera_motion = "wander";
  std::string look = "classic";
  std::string codec = "none";
  std::string hfov_deg;  // empty: the options' focal range
  std::string contact_sheet;
  bool quiet = false;
};

// "a,b,c" as numbers; nullopt when an item is not a number (the caller names the option).
std::optional<std::vector<double>> ParseNumbers(const std::string& text) {
  std::vector<double> numbers;
  std::istringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    try {
      size_t used = 0;
      numbers.push_back(std::stod(item, &used));
      if (used != item.size()) return std::nullopt;
    } catch (const std::exception&) {
      return std::nullopt;
    }
  }
  return numbers;
}

void ParseDistortion(const std::string& text, SynthSequenceOptions& o) {
  if (text == "none") {
    o.distortion = SynthDistortion::kNone;
  } else if (text == "random") {
    o.distortion = SynthDistortion::kRandom;
  } else {
    o.distortion = SynthDistortion::kFixed;
    const auto coefficients = ParseNumbers(text);
    if (!coefficients || coefficients->size() < 4 || coefficients->size() > 5) {
      throw InputError("--distortion", "'" + text + "': expected none, random or k1,k2,p1,p2[,k3]");
    }
    o.distortion_coefficients = *coefficients;
  }
}

// "MIN,MAX" as two numbers; throws InputError naming `what` for anything else.
std::pair<double, double> ParseRange(const std::string& text, const std::string& what) {
  const auto numbers = ParseNumbers(text);
  if (!numbers || numbers->size() != 2)
    throw InputError(what, "'" + text + "': expected MIN,MAX (two numbers)");
  return {(*numbers)[0], (*numbers)[1]};
}

// Labels as colours a reader can tell apart: tissue black, shaft blue, wrist green, jaws red.
cv::Mat ColorizeLabels(const cv::Mat& labels) {
  const cv::Vec3b colours[4] = {{0, 0, 0}, {255, 128, 0}, {0, 200, 0}, {0, 0, 255}};
  cv::Mat out(labels.size(), CV_8UC3);
  for (int v = 0; v < labels.rows; ++v) {
    for (int u = 0; u < labels.cols; ++u)
      out.at<cv::Vec3b>(v, u) = colours[std::min<int>(labels.at<uint8_t>(v, u), 3)];
  }
  return out;
}

// One row per sequence (its first frame, read back from the dataset just written): image |
// depth | labels, at half size.
void WriteContactSheet(const SynthDatasetOptions& o, const std::string& path) {
  std::vector<cv::Mat> rows;
  const int count = std::min(o.sequences, 6);
  for (int s = 0; s < count; ++s) {
    const std::string stem =
        (std::filesystem::path(o.out_dir) / SequenceName(s) / FrameStem(0)).string();
    std::vector<cv::Mat> tiles = {
        ReadImageFile(stem + ".png", cv::IMREAD_COLOR),
        ColorizeDepth(ReadImageFile(stem + ".depth.tiff", cv::IMREAD_UNCHANGED)),
        ColorizeLabels(ReadImageFile(stem + ".mask.png", cv::IMREAD_UNCHANGED))};
    for (cv::Mat& t : tiles) cv::resize(t, t, cv::Size(), 0.5, 0.5, cv::INTER_AREA);
    cv::Mat row;
    cv::hconcat(tiles, row);
    rows.push_back(row);
  }
  cv::Mat sheet;
  cv::vconcat(rows, sheet);
  WriteImageAtomic(path, sheet);
}

int RunSynth(SynthArgs& a) {
  const cv::Size size = ParseSize(a.size, "--size");
  a.dataset.sequence.width = size.width;
  a.dataset.sequence.height = size.height;
  ParseDistortion(a.distortion, a.dataset.sequence);
  a.dataset.sequence.camera_motion = ParseSynthCameraMotion(a.camera_motion, "--camera-motion");
  a.dataset.sequence.look = ParseSynthLook(a.look, "--look");
  if (!a.hfov_deg.empty()) {
    const auto [min_deg, max_deg] = ParseRange(a.hfov_deg, "--hfov-deg");
    SetHorizontalFieldOfView(a.dataset.sequence, min_deg, max_deg, "--hfov-deg");
  }
  if (a.codec != "none" && a.codec != "h264")
    throw InputError("--codec", "'" + a.codec + "': expected none or h264");
  a.dataset.h264 = a.codec == "h264";
  a.dataset.Check();
  ProgressBar progress(std::cerr, !a.quiet && isatty(STDERR_FILENO),
                       a.dataset.sequences * a.dataset.frames);
  const SynthDatasetSummary summary =
      WriteSynthDataset(a.dataset, [&](int done, int) { progress.Tick(done); });
  progress.Done();
  std::cout << "synth: wrote " << summary.frames_written << " frames of " << a.dataset.sequences
            << " sequences (" << summary.train.size() << " train, " << summary.val.size()
            << " val, " << summary.test.size() << " test) to " << a.dataset.out_dir
            << "; rendering " << summary.render_ms_per_frame << " ms/frame, writing "
            << summary.write_ms_per_frame << " ms/frame\n";
  if (!a.contact_sheet.empty()) {
    WriteContactSheet(a.dataset, a.contact_sheet);
    std::cout << "synth: contact sheet " << a.contact_sheet << "\n";
  }
  return 0;
}

}  // namespace

Command SynthCommand() {
  return {
      "synth",
      "render a synthetic endoscopic dataset with ground truth (depth, labels, poses; the layout: "
      "docs/DESIGN.md, File formats)",
      [](CLI::App& sub) -> std::function<int()> {
        auto a = std::make_shared<SynthArgs>();
        SynthDatasetOptions& d = a->dataset;
        sub.add_option("--out", d.out_dir, "output directory")->required();
        sub.add_flag("--overwrite", d.overwrite,
                     "write into a non-empty folder that synth did not write");
        sub.add_option("--sequences", d.sequences, "number of sequences, 1-10000")
            ->capture_default_str();
        sub.add_option("--frames", d.frames, "frames per sequence, >= 1")->capture_default_str();
        sub.add_option("--size", a->size, "WIDTHxHEIGHT, pixels, each side 64-8192")
            ->capture_default_str();
        sub.add_option("--seed", d.seed, "random seed (same seed, same bytes)")
            ->capture_default_str();
        sub.add_option("--radius-mm", d.sequence.radius_mm, "shaft radius, mm, in (0.5, 10]")
            ->capture_default_str();
        sub.add_option("--distortion", a->distortion, "none, random, or k1,k2,p1,p2[,k3]")
            ->capture_default_str();
        sub.add_option("--min-instruments", d.sequence.min_instruments,
                       "instruments per sequence at least, 0-3")
            ->capture_default_str();
        sub.add_option("--max-instruments", d.sequence.max_instruments,
                       "instruments per sequence at most, min-3")
            ->capture_default_str();
        sub.add_option("--smoke-probability", d.sequence.smoke_probability,
                       "chance that a sequence has smoke, 0-1")
            ->capture_default_str();
        sub.add_option(
               "--motion-blur-probability", d.sequence.motion_blur_probability,
               "chance that a sequence has motion blur, 0-1 (it renders 3 sub-frames a frame)")
            ->capture_default_str();
        sub.add_option("--camera-motion", a->camera_motion,
                       "wander (near the cavity's centre) or port (pivoting about a port in the "
                       "wall behind it, with a slow zoom, as a laparoscope)")
            ->capture_default_str();
        sub.add_option("--look", a->look,
                       "classic (metal shafts on pink tissue) or surgical (black, grey, white "
                       "plastic or metal shafts, sleeves, printed marks; dark organs, blood)")
            ->capture_default_str();
        sub.add_option("--hfov-deg", a->hfov_deg,
                       "MIN,MAX: the cameras' horizontal field of view, degrees (default 58,75: "
                       "fx 0.90-0.65 x width, which holds SCARED's 63 and EndoNeRF's da Vinci 59)");
        sub.add_option("--max-tubes", d.sequence.max_tubes,
                       "tubular structures on the wall (vessels, loops of bowel): 0 to N per "
                       "sequence, N in [0, 8]; they change the geometry (0: none)")
            ->capture_default_str();
        sub.add_option("--codec", a->codec,
                       "none, or h264: each sequence's images through H.264 and back, as a "
                       "recording's (the ground truth stays the render's)")
            ->capture_default_str();
        sub.add_option(
               "--camera-speed", d.sequence.camera_speed,
               "how fast the endoscope moves along its path: 0 still, 1 the default, at most 10")
            ->capture_default_str();
        sub.add_option("--val-fraction", d.val_fraction,
                       "share of sequences in the val split, >= 0 (val + test < 1)")
            ->capture_default_str();
        sub.add_option("--test-fraction", d.test_fraction,
                       "share of sequences in the test split, >= 0 (val + test < 1)")
            ->capture_default_str();
        sub.add_flag(
            "--no-noise", [a](int64_t) { a->dataset.render.noise = false; }, "no sensor noise");
        sub.add_option("--threads", d.render.threads, "threads, 0 = all cores")
            ->capture_default_str();
        sub.add_option("--contact-sheet", a->contact_sheet,
                       "also write a PNG of each sequence's first frame: image | depth | labels");
        sub.add_flag("--quiet", a->quiet, "no progress bar");
        return [a] { return RunSynth(*a); };
      }};
}

}  // namespace endoscale::app
