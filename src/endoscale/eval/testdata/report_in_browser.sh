#!/bin/sh
# The evaluation report in a real headless browser (Debian's chromium): synth -> run -> eval
# --report, then chromium loads the page, and its inline checks must have marked the body
# data-figures-ok="true" (every SVG figure laid out, every image decoded) and data-3d-ok="true"
# (the three.js point cloud drew on its canvas), with no script error; a screenshot must come
# out. No network: the page is self-contained.
#   report_in_browser.sh ENDOSCALE PYTHON3 CHROMIUM WORKDIR
set -eu
endoscale=$1 python=$2 chromium=$3 work=$4
rm -rf "$work" && mkdir -p "$work"
"$endoscale" synth --out "$work/data" --sequences 1 --frames 3 --size 320x256 --seed 1 --quiet \
  --min-instruments 1 --max-instruments 1 --smoke-probability 0
"$python" "$(dirname "$0")/true_inverse_depth.py" "$work/data/seq_000" "$work/relative"
"$endoscale" run --input "$work/data/seq_000" --camera "$work/data/seq_000/camera.yaml" \
  --relative-depth "$work/relative" --output "$work/pred" --quiet
"$endoscale" eval --pred "$work/pred" --gt "$work/data/seq_000" --report "$work/report"
# --no-sandbox: CI runs as root; a separate profile so that no running browser is reused.
"$chromium" --headless --no-sandbox --disable-gpu --user-data-dir="$work/profile" \
  --virtual-time-budget=10000 --dump-dom "file://$work/report/report.html" > "$work/dom.html" 2>/dev/null
"$chromium" --headless --no-sandbox --disable-gpu --user-data-dir="$work/profile" \
  --window-size=1300,1800 --screenshot="$work/report.png" "file://$work/report/report.html" 2>/dev/null
body=$(grep -o '<body[^>]*>' "$work/dom.html")
echo "chromium: $body"
case "$body" in *'data-figures-ok="true"'*) ;; *) echo "the figures did not render"; exit 1;; esac
case "$body" in *'data-3d-ok="true"'*) ;; *) echo "the 3D view did not render"; exit 1;; esac
case "$body" in *'data-js-error'*) echo "a script failed"; exit 1;; esac
"$python" - "$work/report.png" <<'PY'
import sys
import numpy as np
from PIL import Image
shot = np.asarray(Image.open(sys.argv[1]).convert("L"), dtype=np.float32)
assert shot.shape[0] >= 1000 and shot.std() > 10, (shot.shape, shot.std())
print("report-in-browser: figures rendered, screenshot %dx%d, grey std %.1f"
      % (shot.shape[1], shot.shape[0], shot.std()))
PY
