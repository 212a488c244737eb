"""Checks `endoscale eval` against an independent NumPy implementation of the metrics.

usage: check_eval_metrics.py ENDOSCALE WORKDIR

Writes random predicted / ground-truth depth maps (float32 TIFF, mm) in two nested layouts
(seq_a/000000.depth.tiff, ...), with unknown (0) predictions, invalid and too-deep ground truth,
runs `endoscale eval --json`, and compares every number to NumPy's to 1e-6 (relative).
"""
import json
import os
import subprocess
import sys

import numpy as np
from PIL import Image

MAX_DEPTH = 150.0


def metrics(pred, gt, median_scaling):
    valid = (gt > 0) & (gt <= MAX_DEPTH)
    known = valid & (pred > 0)
    p = pred[known].astype(np.float64)
    g = gt[known].astype(np.float64)
    ratio = np.median(g) / np.median(p) if median_scaling else 1.0
    p = p * ratio
    thresh = np.maximum(p / g, g / p)
    return {
        "abs_rel": np.mean(np.abs(p - g) / g),
        "sq_rel": np.mean((p - g) ** 2 / g),
        "rmse": np.sqrt(np.mean((p - g) ** 2)),
        "rmse_log": np.sqrt(np.mean((np.log(p) - np.log(g)) ** 2)),
        "mae": np.mean(np.abs(p - g)),
        "a1": np.mean(thresh < 1.25),
        "a2": np.mean(thresh < 1.25 ** 2),
        "a3": np.mean(thresh < 1.25 ** 3),
    }, ratio, int(valid.sum() - known.sum()), int(known.sum())


def main():
    endoscale, work = sys.argv[1], sys.argv[2]
    rng = np.random.default_rng(7)
    frames = []
    for seq in ("seq_a", "seq_b"):
        for i in range(3):
            h, w = 48 + 8 * i, 64
            gt = rng.uniform(20, 170, (h, w)).astype(np.float32)
            gt[rng.random((h, w)) < 0.1] = 0  # no ground truth
            pred = (gt * rng.uniform(0.5, 2.0) * rng.lognormal(0, 0.15, (h, w))).astype(np.float32)
            pred[rng.random((h, w)) < 0.05] = 0  # unknown prediction
            for root, data in (("pred", pred), ("gt", gt)):
                d = os.path.join(work, root, seq)
                os.makedirs(d, exist_ok=True)
                Image.fromarray(data, mode="F").save(os.path.join(d, "%06d.depth.tiff" % i))
            frames.append((pred, gt))
    out = os.path.join(work, "eval.json")
    subprocess.run([endoscale, "eval", "--pred", os.path.join(work, "pred"), "--gt",
                    os.path.join(work, "gt"), "--json", out], check=True)
    got = json.load(open(out))
    worst = 0.0
    for name, scaling in (("median_scaled", True), ("metric", False)):
        per_frame = [metrics(p, g, scaling) for p, g in frames]
        for key in per_frame[0][0]:
            values = np.array([m[0][key] for m in per_frame])
            for value, expected in ((got[name][key], values.mean()), (got[name]["std"][key], values.std())):
                worst = max(worst, abs(value - expected) / max(abs(expected), 1e-12))
        if scaling:
            ratios = np.array([m[1] for m in per_frame])
            worst = max(worst, abs(got["median_scaling_ratio"]["mean"] - ratios.mean()) / ratios.mean())
            worst = max(worst, abs(got["median_scaling_ratio"]["std"] - ratios.std()) / ratios.std())
    unknown = sum(m[2] for m in per_frame)
    counted = sum(m[3] for m in per_frame)
    worst = max(worst, abs(got["unknown_fraction"] - unknown / (unknown + counted)))
    assert worst < 1e-6, worst
    print("largest relative difference from NumPy", worst)


if __name__ == "__main__":
    main()
