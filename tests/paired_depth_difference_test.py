#!/usr/bin/env python3
"""scripts/paired_depth_difference.py on folders with known errors: run A is 5 % too far on
every frame (median-scaled error 0, metric 0.05); run B is exact on three sequences and 10 %
too far on the fourth (metric 0 or 0.1). So B - A is -0.05 on 9 frames and +0.05 on 3: mean
-0.025, B better on 75 % of the frames, and an interval over sequences within [-0.05, +0.05]
that holds the mean; --per-sequence gives each sequence's mean. A frame that only one run has
is left out; no shared frame exits 2.
  paired_depth_difference_test.py SOURCE_DIR WORK_DIR
"""
import os
import re
import shutil
import subprocess
import sys

import cv2
import numpy as np

source, work = sys.argv[1:3]
shutil.rmtree(work, ignore_errors=True)
rng = np.random.default_rng(3)
for s in range(4):
    sequence = f"seq_{s:03d}"
    for root in ("data", "a/pipeline", "b"):
        os.makedirs(os.path.join(work, root, sequence))
    for f in range(3):
        name = f"{f:06d}.depth.tiff"
        gt = (40 + 40 * rng.random((12, 16))).astype(np.float32)
        gt[0, 0] = 0  # unknown ground truth: not counted
        cv2.imwrite(os.path.join(work, "data", sequence, name), gt)
        cv2.imwrite(os.path.join(work, "a/pipeline", sequence, name), 1.05 * gt)
        cv2.imwrite(os.path.join(work, "b", sequence, name), (1.1 if s == 3 else 1.0) * gt)
# A frame of A alone.
cv2.imwrite(os.path.join(work, "a/pipeline/seq_000/000009.depth.tiff"), np.ones((12, 16), np.float32))

script = os.path.join(source, "scripts", "paired_depth_difference.py")
data, a, b = (os.path.join(work, d) for d in ("data", "a", "b"))
out = subprocess.run([sys.executable, script, data, a, b, "--resamples", "2000"],
                     capture_output=True, text=True, check=True).stdout
print(out)
assert out.startswith("12 frames of 4 sequences"), out
number = r"([-+]?[0-9.]+)"
rows = {}
for label in ("median-scaled", "metric"):
    m = re.search(label + r"\s+A " + number + r"\s+B " + number + r"\s+B - A " + number +
                  r"\s+\[" + number + ", " + number + r"\]\s+B better on " + number, out)
    assert m, (label, out)
    rows[label] = [float(x) for x in m.groups()]
mean_a, mean_b, diff, low, high, better = rows["metric"]
assert (mean_a, mean_b, diff, better) == (0.05, 0.025, -0.025, 75), rows["metric"]
assert -0.05 <= low <= diff <= high <= 0.05, rows["metric"]
assert rows["median-scaled"][:3] == [0, 0, 0] and rows["median-scaled"][5] == 0, rows["median-scaled"]

# Per sequence: -0.05 on the three exact ones, +0.05 on the fourth (metric); 0 median-scaled.
per = subprocess.run([sys.executable, script, data, a, b, "--resamples", "10", "--per-sequence"],
                     capture_output=True, text=True, check=True).stdout
for s in range(4):
    m = re.search(rf"seq_{s:03d} \(3 frames\): B - A median-scaled {number}, metric {number}", per)
    assert m, (s, per)
    assert abs(float(m.group(1))) == 0 and float(m.group(2)) == (0.05 if s == 3 else -0.05), per

empty = os.path.join(work, "empty")
os.makedirs(empty)
none = subprocess.run([sys.executable, script, data, a, empty], capture_output=True, text=True)
assert none.returncode == 2, none
print("paired-depth-difference ok")
