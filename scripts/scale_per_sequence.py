#!/usr/bin/env python3
"""Per sequence of a run on a rendered dataset: how far the metric depth's scale is off.

  scale_per_sequence.py RUN_DIR DATASET_DIR

RUN_DIR holds one folder per sequence with <frame>.depth.tiff (endoscale run / eval output: a
variant's folder under eval --tables' --out); DATASET_DIR the dataset (endoscale synth's
layout: <sequence>/<frame>.depth.tiff, mm). For each frame with a metric map, over the pixels
with 0 < gt <= 150 mm and a predicted depth: the metric Abs Rel, the median-scaled Abs Rel, and
the factor median(gt) / median(pred) (1: the scale is right). Prints the means per sequence,
frames without a map left out: a factor off 1 on every frame of a sequence is the network's
bias there, which no temporal filter removes.
"""
import glob
import os
import sys

import cv2
import numpy as np


def frame_figures(pred_path, gt_path):
    gt = cv2.imread(gt_path, cv2.IMREAD_UNCHANGED)
    pred = cv2.imread(pred_path, cv2.IMREAD_UNCHANGED)
    if gt is None or pred is None:
        raise SystemExit(f"cannot read {pred_path} or {gt_path}")
    valid = (gt > 0) & (gt <= 150) & (pred > 0)
    if not valid.any():
        return None
    g, p = gt[valid].astype(np.float64), pred[valid].astype(np.float64)
    factor = np.median(g) / np.median(p)
    return (np.mean(np.abs(p - g) / g), np.mean(np.abs(p * factor - g) / g), factor)


def main():
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    run, data = sys.argv[1:]
    print("| sequence | frames | metric Abs Rel | median-scaled Abs Rel | median(gt) / median(pred) |")
    print("|---|---:|---:|---:|---:|")
    for sequence in sorted(os.listdir(run)):
        rows = []
        for pred in sorted(glob.glob(os.path.join(run, sequence, "*.depth.tiff"))):
            frame = os.path.basename(pred)[: -len(".depth.tiff")]
            figures = frame_figures(pred, os.path.join(data, sequence, frame + ".depth.tiff"))
            if figures:
                rows.append(figures)
        if rows:
            m = np.mean(rows, axis=0)
            print(f"| {sequence} | {len(rows)} | {m[0]:.4f} | {m[1]:.4f} | {m[2]:.3f} |")


if __name__ == "__main__":
    main()
