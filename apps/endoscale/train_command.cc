#include <unistd.h>

#include <CLI/CLI.hpp>
#include <iostream>

#include "commands.h"
#include "endoscale/core/errors.h"
#include "endoscale/depth/depth_estimator.h"
#include "endoscale/train/seg_training.h"

namespace endoscale::app {
namespace {

struct TrainSegArgs {
  train::SegTrainingOptions options;
  std::string size = "320x256";
  bool quiet = false;
};

int RunTrainSeg(TrainSegArgs& a) {
  const cv::Size size = ParseSize(a.size, "--size");
  a.options.size = size;
  const train::SegTrainingResult r =
      train::TrainSegmenter(a.options, std::cerr, !a.quiet && isatty(STDERR_FILENO));
  if (r.epochs.empty()) {
    std::cout << "train seg: nothing to do (already at epoch " << a.options.epochs << ")\n";
    return 0;
  }
  const train::SegEpochLog& last = r.epochs.back();
  std::cout << "train seg: " << r.train_frames << " training / " << r.val_frames
            << " validation frames; last epoch " << last.epoch << ": val mIoU " << last.val_miou
            << ", " << last.samples_per_second << " samples/s; best weights " << r.weights
            << ", log " << a.options.out_dir << "/log.csv\n";
  return 0;
}

}  // namespace

Command TrainCommand() {
  return {
      "train",
      "train the project's models on a synthetic dataset (train seg: the lite U-Net segmenter)",
      [](CLI::App& sub) -> std::function<int()> {
        sub.require_subcommand(1);
        CLI::App* seg = sub.add_subcommand("seg", "train the lite U-Net for the parts labels");
        auto a = std::make_shared<TrainSegArgs>();
        train::SegTrainingOptions& o = a->options;
        seg->add_option("--data", o.data_dir, "dataset in endoscale synth's layout")->required();
        seg->add_option("--out", o.out_dir, "output directory (checkpoint, log.csv, weights)")
            ->required();
        seg->add_option("--epochs", o.epochs)->capture_default_str();
        seg->add_option("--batch", o.batch)->capture_default_str();
        seg->add_option("--size", a->size, "training size WxH (multiples of 16)")
            ->capture_default_str();
        seg->add_option("--lr", o.learning_rate)->capture_default_str();
        seg->add_option("--lr-step", o.lr_step_epochs,
                        "halve the learning rate every N epochs (0: never)")
            ->capture_default_str();
        seg->add_option("--threads", o.threads, "0 = all cores");
        seg->add_option("--seed", o.seed)->capture_default_str();
        seg->add_option("--max-frames", o.max_frames, "use only the first N training frames");
        seg->add_flag("--resume", o.resume, "continue from OUT/checkpoint.pt");
        seg->add_flag("--quiet", a->quiet, "no progress bar");
        return [a] { return RunTrainSeg(*a); };
      }};
}

}  // namespace endoscale::app
