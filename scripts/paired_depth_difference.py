#!/usr/bin/env python3
"""Whether one model's depth is better than another's on the same rendered frames, or the two
cannot be told apart: a paired comparison with a bootstrap over sequences.

  paired_depth_difference.py DATASET_DIR RUN_A RUN_B [--resamples N] [--seed S]

RUN_A and RUN_B are two runs over the same frames (endoscale eval --dataset D --out R: R/pipeline,
or any folder of <sequence>/<frame>.depth.tiff); DATASET_DIR is the dataset (endoscale synth's
layout: <sequence>/<frame>.depth.tiff, mm). Per frame, over the pixels with 0 < gt <= 150 mm that
both runs predict: the median-scaled Abs Rel (prediction times median(gt) / median(pred)) and
the metric one (as predicted). Prints the means of A and of B and the mean of B - A with a 95 %
interval from resampling whole sequences with replacement (frames of a sequence share a scene,
so they are not independent samples). An interval that holds 0 means this test split cannot
tell the two apart. Exits 2 when the runs share no frame.
"""
import argparse
import glob
import os
import sys

import cv2
import numpy as np

MAX_DEPTH_MM = 150  # as endoscale eval (DepthMetricsOptions.max_depth_mm)
TIE = 1e-6  # Abs Rel differences below this are float32 rounding, not one model being better


def depth_folder(run):
    pipeline = os.path.join(run, "pipeline")
    return pipeline if os.path.isdir(pipeline) else run


def read_depth(path):
    depth = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    if depth is None or depth.dtype != np.float32:
        sys.exit(f"{path}: not a float depth TIFF")
    return depth


def frame_errors(gt, pred_a, pred_b):
    """(median-scaled, metric) Abs Rel of A and of B over the pixels both predict."""
    counted = (gt > 0) & (gt <= MAX_DEPTH_MM) & (pred_a > 0) & (pred_b > 0)
    g = gt[counted].astype(np.float64)
    errors = []
    for pred in (pred_a, pred_b):
        p = pred[counted].astype(np.float64)
        scaled = p * (np.median(g) / np.median(p))
        errors += [np.mean(np.abs(scaled - g) / g), np.mean(np.abs(p - g) / g)]
    return errors


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dataset")
    parser.add_argument("run_a")
    parser.add_argument("run_b")
    parser.add_argument("--resamples", type=int, default=10000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--per-sequence", action="store_true",
                        help="also each sequence's mean difference (what the interval resamples)")
    args = parser.parse_args()

    folder_a, folder_b = depth_folder(args.run_a), depth_folder(args.run_b)
    sequences, errors = [], []
    for path_a in sorted(glob.glob(os.path.join(folder_a, "*", "*.depth.tiff"))):
        sequence, name = path_a.split(os.sep)[-2], os.path.basename(path_a)
        path_b = os.path.join(folder_b, sequence, name)
        path_gt = os.path.join(args.dataset, sequence, name)
        if not (os.path.exists(path_b) and os.path.exists(path_gt)):
            continue
        gt = read_depth(path_gt)
        pred_a, pred_b = read_depth(path_a), read_depth(path_b)
        if not ((gt > 0) & (pred_a > 0) & (pred_b > 0)).any():
            continue
        sequences.append(sequence)
        errors.append(frame_errors(gt, pred_a, pred_b))
    if not errors:
        print(f"no frame is in both {folder_a} and {folder_b} with ground truth in {args.dataset}")
        sys.exit(2)

    errors = np.array(errors)
    names = sorted(set(sequences))
    rows_of = {s: np.flatnonzero(np.array(sequences) == s) for s in names}
    rng = np.random.default_rng(args.seed)
    print(f"{len(errors)} frames of {len(names)} sequences; B - A, 95 % interval over sequences")
    for label, col in (("median-scaled", 0), ("metric", 1)):
        a, b = errors[:, col], errors[:, col + 2]
        diff = b - a
        resampled = [
            diff[np.concatenate([rows_of[s] for s in rng.choice(names, len(names))])].mean()
            for _ in range(args.resamples)
        ]
        low, high = np.percentile(resampled, [2.5, 97.5])
        print(f"{label:14s} A {a.mean():.4f}  B {b.mean():.4f}  B - A {diff.mean():+.4f}  "
              f"[{low:+.4f}, {high:+.4f}]  B better on {np.mean(diff < -TIE) * 100:.0f} % of frames")
    if args.per_sequence:
        for s in names:
            rows = rows_of[s]
            median, metric = (errors[rows, col + 2] - errors[rows, col] for col in (0, 1))
            print(f"  {s} ({len(rows)} frames): B - A median-scaled {median.mean():+.4f}, "
                  f"metric {metric.mean():+.4f}")


if __name__ == "__main__":
    main()
