#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>

#include "commands.h"
#include "endoscale/core/errors.h"
#include "endoscale/eval/depth_evaluation.h"
#include "endoscale/io/files.h"

namespace endoscale::app {
namespace {

struct EvalArgs {
  std::string pred, gt, json;
  double max_depth_mm = 150;
};

void PrintRow(const char* name, const MetricsSummary& s) {
  std::printf("%-14s %7.4f %8.3f %8.3f %8.4f %8.3f %6.3f %6.3f %6.3f   (%d frames)\n", name,
              s.mean.abs_rel, s.mean.sq_rel, s.mean.rmse, s.mean.rmse_log, s.mean.mae, s.mean.a1,
              s.mean.a2, s.mean.a3, s.frames);
}

int RunEval(const EvalArgs& a) {
  if (!(a.max_depth_mm > 0)) throw InputError("--max-depth", "must be positive");
  const std::vector<DepthPair> pairs = MatchDepthFiles(a.pred, a.gt);
  const DepthEvaluation e = EvaluateDepth(pairs, a.max_depth_mm);
  std::printf("%-14s %7s %8s %8s %8s %8s %6s %6s %6s\n", "", "AbsRel", "SqRel", "RMSE", "RMSElog",
              "MAE", "d1", "d2", "d3");
  PrintRow("median-scaled", e.median_scaled);
  PrintRow("metric", e.metric);
  std::printf("median-scaling ratio %.4f +- %.4f; %.2f %% of valid ground truth left unknown\n",
              e.ratio_mean, e.ratio_std, 100 * e.unknown_fraction);
  if (e.pose.instruments > 0) {
    std::printf(
        "pose (%d instruments, %d missed): Ori X %.2f, Ori Y %.2f, angle %.2f deg; tip %.2f / %.2f "
        "/ %.2f mm\n",
        e.pose.instruments, e.pose.missed, e.pose.ori_x, e.pose.ori_y, e.pose.angle, e.pose.tip_x,
        e.pose.tip_y, e.pose.tip_z);
  }
  for (const std::string& s : e.skipped) std::cerr << "eval: skipped " << s << "\n";
  if (!a.json.empty()) {
    WriteFileAtomic(a.json, e.ToJson());
    std::cout << "eval: wrote " << a.json << "\n";
  }
  return 0;
}

}  // namespace

Command EvalCommand() {
  return {"eval", "depth metrics (median-scaled and metric) and pose errors against ground truth",
          [](CLI::App& sub) -> std::function<int()> {
            auto a = std::make_shared<EvalArgs>();
            sub.add_option("--pred", a->pred,
                           "predictions: <name>.depth.tiff (and <name>.json), as run writes")
                ->required();
            sub.add_option("--gt", a->gt,
                           "ground truth: <name>.depth.tiff (and <name>.json), as synth writes")
                ->required();
            sub.add_option("--max-depth", a->max_depth_mm, "mm; pixels with 0 < gt <= this count")
                ->capture_default_str();
            sub.add_option("--json", a->json, "write the metrics as JSON");
            return [a] { return RunEval(*a); };
          }};
}

}  // namespace endoscale::app
