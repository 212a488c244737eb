#!/usr/bin/env python3
"""Checks what scale_link_eval.sh ran: per frame, the metric Abs Rel, the map's own
median-scaled Abs Rel and the scale factor median(gt) / median(pred) over valid pixels
(0 < gt <= 150 mm, pred > 0), for each map kind, clean and distorted, against the bounds of the
scale-link issue:
  proportional maps: median metric Abs Rel <= 1.3 x median median-scaled Abs Rel, and
                     mean |scale - 1| <= 0.025;
  affine maps (--scale-model affine): Abs Rel <= 0.03 and |scale - 1| <= 0.03 (means).
Frames without any scale (no usable tool yet, or every fit refused) are counted, not scored;
at most half the frames may lack one.
It also reports how often the scale's error |log scale| lies within the record's 2 log_std.
  scale_link_check.py WORKDIR
"""
import glob
import json
import os
import sys

import numpy as np
from PIL import Image

work = sys.argv[1]
ok = True
print("| scenes | map | frames | metric Abs Rel (median) | median-scaled Abs Rel (median) | "
      "ratio | mean abs(scale - 1) | frames without scale | error within 2 log_std |")
print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
for distortion in ("none", "random"):
    for kind in ("depth", "disparity", "affine"):
        metric, scaled, scale_err, missing, covered = [], [], [], 0, 0
        for run in sorted(glob.glob(os.path.join(work, "runs", distortion, "seq_*", kind))):
            seq = os.path.join(work, distortion, os.path.basename(os.path.dirname(run)))
            for gt_path in sorted(glob.glob(os.path.join(seq, "*.depth.tiff"))):
                pred_path = os.path.join(run, os.path.basename(gt_path))
                if not os.path.exists(pred_path):
                    missing += 1
                    continue
                gt = np.array(Image.open(gt_path), dtype=np.float64)
                pred = np.array(Image.open(pred_path), dtype=np.float64)
                valid = (gt > 0) & (gt <= 150) & (pred > 0)
                g, p = gt[valid], pred[valid]
                metric.append(np.mean(np.abs(p - g) / g))
                s = np.median(g) / np.median(p)
                scaled.append(np.mean(np.abs(p * s - g) / g))
                scale_err.append(abs(s - 1))
                record = json.load(open(pred_path.replace(".depth.tiff", ".json")))
                covered += abs(np.log(s)) <= 2 * record["scale"]["log_std"]
        m, q, e = np.median(metric), np.median(scaled), np.mean(scale_err)
        if kind == "affine":
            good = np.mean(metric) <= 0.03 and e <= 0.03
        else:
            good = m <= 1.3 * q and e <= 0.025
        good = good and 2 * missing <= missing + len(metric)
        ok = ok and good
        print("| %s | %s | %d | %.4f | %.4f | %.2f | %.4f | %d | %.0f %% |%s" %
              ("distorted" if distortion == "random" else "clean", kind, len(metric), m, q,
               m / q, e, missing, 100.0 * covered / len(metric), "" if good else "  <- FAIL"))
print("scale-link: %s" % ("all bounds hold" if ok else "a bound failed"))
sys.exit(0 if ok else 1)
