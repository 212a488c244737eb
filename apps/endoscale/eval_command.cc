#include <CLI/CLI.hpp>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "cli_vocabulary.h"
#include "commands.h"
#include "endoscale/core/errors.h"
#include "endoscale/depth/depth_estimator.h"
#include "endoscale/eval/dataset_benchmark.h"
#include "endoscale/eval/depth_evaluation.h"
#include "endoscale/eval/report.h"
#include "endoscale/io/files.h"
#include "endoscale/io/output_folder.h"

namespace endoscale::app {
namespace {

struct EvalArgs {
  std::string pred, gt, json, report;
  double max_depth_mm = 150;
  // --dataset: run the pipeline on a split first.
  DatasetBenchmarkOptions dataset;
  bool tables = false;
  RunOptions run;
  std::string size, fuse_size, scale_model = "scale", precision = "auto", preset = "fast";
  bool overwrite = false;
};

// The output folders and files, checked (and the folders made) before any work starts.
void PrepareOutputs(const EvalArgs& a) {
  const std::vector<std::string> inputs = {a.pred, a.gt, a.dataset.dataset_dir};
  if (!a.report.empty()) PrepareOutputFolder(a.report, "eval", inputs, a.overwrite);
  if (!a.json.empty()) CheckOutputIsNotAnInput(a.json, inputs);
}

void PrintRow(const char* name, const MetricsSummary& s) {
  std::printf("%-14s %7.4f %8.3f %8.3f %8.4f %8.3f %6.3f %6.3f %6.3f   (%d frames)\n", name,
              s.mean.abs_rel, s.mean.sq_rel, s.mean.rmse, s.mean.rmse_log, s.mean.mae, s.mean.a1,
              s.mean.a2, s.mean.a3, s.frames);
}

void PrintEvaluation(const DepthEvaluation& e) {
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
}

int RunDatasetEval(EvalArgs& a) {
  a.dataset.max_depth_mm = a.max_depth_mm;
  a.dataset.overwrite = a.overwrite;
  ApplyPreset(a.preset, a.size, a.fuse_size);
  if (!a.size.empty()) a.run.depth.size = ParseSize(a.size, "--size");
  if (!a.fuse_size.empty()) a.run.depth.fuse_size = ParseSize(a.fuse_size, "--fuse-size");
  a.run.frame.fit.model = ParseScaleModel(a.scale_model, "--scale-model");
  std::vector<PipelineVariant> variants;
  if (a.tables) {
    const std::string layout = a.dataset.layout == "auto"
                                   ? ToString(DetectDatasetLayout(a.dataset.dataset_dir))
                                   : a.dataset.layout;
    variants = PaperVariants(a.run, /*dataset_has_masks=*/layout == "synth");
  } else {
    PipelineVariant v;
    v.name = "pipeline";
    v.description = "pipeline";
    v.run = a.run;
    variants.push_back(v);
  }
  // Each variant's own precision: auto is fp32 in the one under the affine scale model.
  for (PipelineVariant& v : variants)
    v.run.model.precision = ResolvePrecision(a.precision, "--precision", v.run);
  const DatasetBenchmark b = RunDatasetBenchmark(a.dataset, variants, std::cerr);
  std::printf("%s dataset %s: %zu sequences\n", ToString(b.layout).c_str(),
              a.dataset.dataset_dir.c_str(), b.sequences.size());
  for (const VariantResult& v : b.variants) {
    std::printf("\n%s (%d frames, %.1f ms/frame):\n", v.variant.description.c_str(), v.frames,
                v.ms_per_frame);
    PrintEvaluation(v.overall);
  }
  if (a.tables) {
    WriteTables(b, a.dataset.out_dir);
    std::printf("\n%s\n%s\n%s", Table1Markdown(b).c_str(), Table2Markdown(b).c_str(),
                Table3Markdown(b).c_str());
    std::cout << "eval: wrote the tables (tables.md, table1-3 .md/.csv, tables.json) to "
              << a.dataset.out_dir << "\n";
  }
  if (!a.json.empty()) {
    WriteFileAtomic(a.json, TablesJson(b));
    std::cout << "eval: wrote " << a.json << "\n";
  }
  if (!a.report.empty()) {
    const VariantResult& v = b.variants.front();  // "pipeline"
    ReportOptions options;
    options.overwrite = a.overwrite;
    options.title = "endoscale on " + a.dataset.dataset_dir + " (" + v.variant.description + ")";
    options.max_depth_mm = a.max_depth_mm;
    const std::string page = WriteReport(
        MatchDepthFiles((std::filesystem::path(a.dataset.out_dir) / v.variant.name).string(),
                        b.gt_root),
        v.overall, a.report, options);
    std::cout << "eval: wrote " << page << "\n";
  }
  return 0;
}

int RunEval(EvalArgs& a) {
  if (!(a.max_depth_mm > 0)) throw InputError("--max-depth", "must be positive");
  PrepareOutputs(a);
  if (!a.dataset.dataset_dir.empty()) {
    if (!a.pred.empty() || !a.gt.empty())
      throw InputError("--dataset", "give either --dataset or --pred and --gt, not both");
    return RunDatasetEval(a);
  }
  if (a.pred.empty() || a.gt.empty())
    throw InputError("--pred/--gt", "both are required (or --dataset)");
  const std::vector<DepthPair> pairs = MatchDepthFiles(a.pred, a.gt);
  const DepthEvaluation e = EvaluateDepth(pairs, a.max_depth_mm);
  PrintEvaluation(e);
  if (!a.json.empty()) {
    WriteFileAtomic(a.json, e.ToJson());
    std::cout << "eval: wrote " << a.json << "\n";
  }
  if (!a.report.empty()) {
    ReportOptions options;
    options.overwrite = a.overwrite;
    options.title = "endoscale: " + a.pred + " against " + a.gt;
    options.max_depth_mm = a.max_depth_mm;
    std::cout << "eval: wrote " << WriteReport(pairs, e, a.report, options) << "\n";
  }
  return 0;
}

}  // namespace

Command EvalCommand() {
  return {
      "eval", "depth metrics (median-scaled and metric) and pose errors against ground truth",
      [](CLI::App& sub) -> std::function<int()> {
        auto a = std::make_shared<EvalArgs>();
        sub.add_option("--pred", a->pred,
                       "predictions: <name>.depth.tiff (and <name>.json), as run writes");
        sub.add_option("--gt", a->gt,
                       "ground truth: <name>.depth.tiff (and <name>.json), as synth writes");
        DatasetBenchmarkOptions& d = a->dataset;
        sub.add_option("--dataset", d.dataset_dir,
                       "run the pipeline on a dataset first (synth, SCARED or Hamlyn layout)");
        sub.add_option("--out", d.out_dir, "with --dataset: where runs and tables go");
        sub.add_option("--layout", d.layout, "auto, synth, scared, hamlyn")->capture_default_str();
        sub.add_option("--split", d.split, "synthetic split (train, val, test, all)")
            ->capture_default_str();
        sub.add_option("--max-frames", d.convert.max_frames_per_sequence, "per sequence (0: all)")
            ->capture_default_str();
        sub.add_option("--every", d.convert.every, "every n-th frame")->capture_default_str();
        sub.add_flag("--tables", a->tables,
                     "run the paper's variants and write Tables 1-3 (Markdown, CSV, JSON)");
        sub.add_option("--weights", a->run.weights, "depth model (default: the shipped one)");
        sub.add_option("--segmenter", a->run.segmenter.name,
                       "color, lite, unet11, unet16, albunet, linknet34")
            ->capture_default_str();
        sub.add_option("--seg-weights", a->run.segmenter.weights, "segmenter weights");
        sub.add_option(
               "--precision", a->precision,
               "depth network: auto (bf16 on CPUs with AVX512-BF16 or AMX, else fp32; fp32 under "
               "the affine scale model), fp32, bf16, "
               "int8 (from the weights' int8_ranges.json); the lite segmenter runs in bf16 with a "
               "bf16 depth network")
            ->check(CLI::IsMember({"auto", "fp32", "bf16", "int8"}))
            ->capture_default_str();
        sub.add_option("--scale-model", a->scale_model,
                       "with --dataset: scale (D = eta f(z)) or affine (D = eta f(z) + gamma); "
                       "--tables adds a row for the other")
            ->check(CLI::IsMember({"scale", "affine"}))
            ->capture_default_str();
        sub.add_option("--preset", a->preset, std::string(kPresetHelp) + " (without --tables)")
            ->check(CLI::IsMember({"fast", "paper"}))
            ->capture_default_str();
        sub.add_option("--size", a->size, "network size WxH (without --tables)");
        sub.add_option("--fuse-size", a->fuse_size, "fusion size WxH (without --tables)");
        sub.add_option("--max-depth", a->max_depth_mm, "mm; pixels with 0 < gt <= this count")
            ->capture_default_str();
        sub.add_option("--json", a->json, "write the metrics as JSON");
        sub.add_option("--report", a->report,
                       "write DIR/report.html (self-contained: figures, error maps)");
        sub.add_flag("--overwrite", a->overwrite,
                     "write into non-empty folders that eval did not write (never into an "
                     "input folder)");
        return [a] { return RunEval(*a); };
      }};
}

}  // namespace endoscale::app
