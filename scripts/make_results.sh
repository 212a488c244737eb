#!/usr/bin/env bash
# Re-makes results/ (the tables the README quotes): renders the evaluation dataset (640x512,
# seed 2024; the shipped depth model was trained on seed 200's sequences), runs the paper's
# pipeline variants on its test split with the shipped models and writes Tables 1-3 (Markdown,
# CSV, JSON) and the HTML report. About 5 minutes on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/build.sh
work=${ENDOSCALE_RESULTS_WORK:-/tmp/endoscale-results}
rm -rf "$work" results/report  # re-made whole: the report folder is eval's own again
build/apps/endoscale/endoscale synth --out "$work/data" --sequences 20 --frames 8 --size 640x512 \
  --seed 2024 --quiet
build/apps/endoscale/endoscale eval --dataset "$work/data" --split test --out "$work/runs" \
  --tables --report results/report | tee "$work/eval.txt"
mkdir -p results
cp "$work"/runs/table[123].md "$work"/runs/table[123].csv "$work/runs/tables.md" "$work/runs/tables.json" \
  results/
echo "make_results: wrote results/ (tables.md, table1-3 .md/.csv, tables.json, report/report.html)"
