#!/bin/sh
# synth -> run -> eval end to end: renders a sequence, gives `run` the true inverse depth as the
# "relative" depth (an ideal network, so that what is measured is the geometry: segmentation,
# shaft edges, pose and scale from the rendered image) and evaluates against the ground truth.
#   synth_run_eval.sh ENDOSCALE PYTHON3 WORKDIR [SEED]
set -eu
endoscale=$1 python=$2 work=$3 seed=${4:-2}
rm -rf "$work" && mkdir -p "$work"
"$endoscale" synth --out "$work/data" --sequences 1 --frames 4 --size 320x256 --seed "$seed" --quiet \
  --min-instruments 1 --max-instruments 1 --smoke-probability 0
"$python" "$(dirname "$0")/true_inverse_depth.py" "$work/data/seq_000" "$work/relative"
"$endoscale" run --input "$work/data/seq_000" --camera "$work/data/seq_000/camera.yaml" \
  --relative-depth "$work/relative" --relative-kind disparity --output "$work/pred" --quiet
"$endoscale" eval --pred "$work/pred" --gt "$work/data/seq_000" --json "$work/eval.json"
"$python" - "$work/eval.json" <<'PY'
import json, sys
e = json.load(open(sys.argv[1]))
assert e["metric"]["frames"] == 4, e
# Loose bounds on depth: the relative depth is ideal, but the scale comes from the colour
# segmenter's binary mask (docs/results.md: other seeds do worse, seed 5 metric Abs Rel 0.27).
# The tip, placed at the shaft's change of finish on the image, is within 3 mm on this seed
# (it was 10.6 / 3.2 / 2.4 mm when it stopped at the clevis' end).
assert e["median_scaled"]["abs_rel"] < 0.05, e["median_scaled"]
assert e["metric"]["abs_rel"] < 0.15, e["metric"]
assert e["pose"]["instruments"] == 4 and e["pose"]["angle"] < 10, e["pose"]
assert max(e["pose"]["tip_x"], e["pose"]["tip_y"], e["pose"]["tip_z"]) < 3, e["pose"]
print("synth-run-eval metric abs_rel %.4f, scale ratio %.4f, pose angle %.2f deg, tip %.2f/%.2f/%.2f mm"
      % (e["metric"]["abs_rel"], e["median_scaling_ratio"]["mean"], e["pose"]["angle"],
         e["pose"]["tip_x"], e["pose"]["tip_y"], e["pose"]["tip_z"]))
PY
