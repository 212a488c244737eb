#!/usr/bin/env python3
"""Route (b) of the real-frame issue, measured: a geometric shaft detector that needs no training.

A shaft's silhouette is two long straight edges that enter from the image border. This detector
finds line segments (OpenCV's LSD), joins collinear ones into long lines, and pairs lines that:
  - are within 25 deg of parallel and do not cross over their common extent;
  - overlap along at least half of the shorter one and 8 % of the image width;
  - are 8 px to half the image width apart;
  - reach the border with one end of their common extent (within 6 % of the width);
  - differ from the bands just outside each of them (Lab distance of the means >= 12).
Pairs are taken widest-first (width x overlap), each line once, and a pair lying mostly inside
a taken one is dropped (a highlight's edges inside a shaft). The mask is the quadrilateral of
each pair's common extent. Thresholds are in pixels at a width of 640 (the image is resized to
it) and were set by looking at 6 rendered frames of seed 5, not at the real data.

It is measured against what ships (the colour segmenter, `endoscale segment`), alone and as a
union with it:
  - rendered frames (`endoscale synth`'s layout, a split): instrument IoU summed over frames (and
    the line pairs' against the shafts alone, what they look for), and the share of the
    line-pair mask on a tool;
  - a frame with a truth mask (--frame IMAGE --truth MASK [MASK ...]): IoU;
  - a video (--video FILE): frames with a pair, and pairs inside / outside the colour mask.
It is a development tool: the figures go to docs/results.md; nothing here ships.

  /usr/bin/python3 bench/line_pair_route.py --endoscale build/apps/endoscale/endoscale \\
      --dataset /tmp/syn --split test
"""
import argparse
import json
import math
import os
import subprocess
import sys
import tempfile

import cv2
import numpy as np

WORK_WIDTH = 640


def detect_segments(gray):
    lsd = cv2.createLineSegmentDetector(cv2.LSD_REFINE_STD)
    found = lsd.detect(cv2.GaussianBlur(gray, (0, 0), 1.0))[0]
    return np.zeros((0, 4)) if found is None else found.reshape(-1, 4).astype(np.float64)


def join_collinear(segments, width, angle_tol_deg=2.0, dist_tol_px=2.5):
    """Long lines from collinear segments: the longest seeds a line, others within the angle and
    distance join it; the line is refitted on the members' end points, weighted by length."""
    lengths = np.hypot(segments[:, 2] - segments[:, 0], segments[:, 3] - segments[:, 1])
    order = np.argsort(-lengths)
    used = np.zeros(len(segments), bool)
    lines = []
    for i in order:
        if used[i] or lengths[i] < 0.04 * width:
            continue
        x0, y0, x1, y1 = segments[i]
        d = np.array([x1 - x0, y1 - y0]) / lengths[i]
        n = np.array([-d[1], d[0]])
        c = n @ [x0, y0]
        members = [i]
        used[i] = True
        for j in order:
            if used[j] or lengths[j] < 0.015 * width:
                continue
            a, b, e, f = segments[j]
            dj = np.array([e - a, f - b]) / lengths[j]
            if abs(d @ dj) < math.cos(math.radians(angle_tol_deg)):
                continue
            if abs(n @ [a, b] - c) > dist_tol_px or abs(n @ [e, f] - c) > dist_tol_px:
                continue
            members.append(j)
            used[j] = True
        points = np.concatenate([segments[members, :2], segments[members, 2:]])
        weights = np.concatenate([lengths[members], lengths[members]])
        mean = (points * weights[:, None]).sum(0) / weights.sum()
        scatter = ((points - mean).T * weights) @ (points - mean)
        direction = np.linalg.eigh(scatter)[1][:, 1]
        t = (points - mean) @ direction
        cover = lengths[members].sum()
        if cover >= 0.10 * width:
            lines.append(dict(mean=mean, d=direction, t0=t.min(), t1=t.max(), cover=cover))
    return lines


def polygon_mean(lab, polygon):
    mask = np.zeros(lab.shape[:2], np.uint8)
    cv2.fillPoly(mask, [np.round(polygon).astype(np.int32)], 1)
    pixels = lab[mask > 0].astype(np.float64)
    return None if len(pixels) < 30 else pixels.mean(0)


def point_on(line, mid, dm, t):
    """The point of `line` whose projection on the pair's mean direction dm is t."""
    p = mid + dm * t
    u = ((p - line["mean"]) @ dm) / (line["d"] @ dm)
    return line["mean"] + line["d"] * u


def candidate_pair(lab, a, b, width, height):
    if abs(a["d"] @ b["d"]) < math.cos(math.radians(25)):
        return None
    db = b["d"] if b["d"] @ a["d"] > 0 else -b["d"]
    dm = a["d"] + db
    dm /= np.linalg.norm(dm)
    mid = (a["mean"] + b["mean"]) / 2

    def extent(line):
        ends = [line["mean"] + line["d"] * line["t0"], line["mean"] + line["d"] * line["t1"]]
        return sorted([(p - mid) @ dm for p in ends])

    (a0, a1), (b0, b1) = extent(a), extent(b)
    lo, hi = max(a0, b0), min(a1, b1)
    if hi - lo < 0.5 * min(a1 - a0, b1 - b0) or hi - lo < 0.08 * width:
        return None
    pa0, pa1, pb0, pb1 = (point_on(a, mid, dm, lo), point_on(a, mid, dm, hi),
                          point_on(b, mid, dm, lo), point_on(b, mid, dm, hi))
    w0, w1 = np.linalg.norm(pa0 - pb0), np.linalg.norm(pa1 - pb1)
    if min(w0, w1) < 8 or max(w0, w1) > 0.5 * width or (pa0 - pb0) @ (pa1 - pb1) <= 0:
        return None

    def to_border(p):
        return min(p[0], p[1], width - 1 - p[0], height - 1 - p[1])

    if min(to_border((pa0 + pb0) / 2), to_border((pa1 + pb1) / 2)) > 0.06 * width:
        return None

    def inward(p, q, s):
        return p + (q - p) * s / np.linalg.norm(q - p)

    inside = polygon_mean(lab, np.array([inward(pa0, pb0, 3), inward(pa1, pb1, 3),
                                         inward(pb1, pa1, 3), inward(pb0, pa0, 3)]))
    if inside is None:
        return None
    contrast = math.inf
    for p0, p1, q0, q1 in [(pa0, pa1, pb0, pb1), (pb0, pb1, pa0, pa1)]:
        band = np.array([inward(p0, q0, -3), inward(p1, q1, -3), inward(p1, q1, -12),
                         inward(p0, q0, -12)])
        outside = polygon_mean(lab, band)
        if outside is None:
            return None
        contrast = min(contrast, np.linalg.norm(inside - outside))
    if contrast < 12:
        return None
    return dict(polygon=np.array([pa0, pa1, pb1, pb0]), score=(hi - lo) * max(w0, w1))


def line_pair_mask(bgr):
    """The detector's instrument mask (0 / 255) at the image's size, and its pair count."""
    height0, width0 = bgr.shape[:2]
    scale = WORK_WIDTH / width0
    small = cv2.resize(bgr, (WORK_WIDTH, round(height0 * scale)), interpolation=cv2.INTER_AREA)
    height, width = small.shape[:2]
    lab = cv2.cvtColor(small, cv2.COLOR_BGR2Lab)
    lines = join_collinear(detect_segments(cv2.cvtColor(small, cv2.COLOR_BGR2GRAY)), width)
    pairs = []
    for i in range(len(lines)):
        for j in range(i + 1, len(lines)):
            p = candidate_pair(lab, lines[i], lines[j], width, height)
            if p:
                pairs.append((p, i, j))
    pairs.sort(key=lambda x: -x[0]["score"])
    mask = np.zeros((height, width), np.uint8)
    used, taken = set(), 0
    for p, i, j in pairs:
        if i in used or j in used:
            continue
        one = np.zeros_like(mask)
        cv2.fillPoly(one, [np.round(p["polygon"]).astype(np.int32)], 255)
        if (one & mask).sum() > 0.5 * one.sum():
            continue  # inside a taken pair: a highlight's or a stripe's edges
        used |= {i, j}
        mask |= one
        taken += 1
    return cv2.resize(mask, (width0, height0), interpolation=cv2.INTER_NEAREST), taken


def color_mask(endoscale, image_path, work):
    out = os.path.join(work, "color.png")
    subprocess.run([endoscale, "segment", "--input", image_path, "--output", out], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return (cv2.imread(out, cv2.IMREAD_UNCHANGED) > 0).astype(np.uint8) * 255


class Iou:
    def __init__(self):
        self.inter, self.union = 0, 0

    def add(self, predicted, truth):
        self.inter += int(np.count_nonzero((predicted > 0) & truth))
        self.union += int(np.count_nonzero((predicted > 0) | truth))

    def value(self):
        return self.inter / max(1, self.union)


def measure_dataset(args, work):
    with open(os.path.join(args.dataset, "splits.json")) as f:
        sequences = json.load(f)[args.split]
    ious = {"line pairs": Iou(), "colour": Iou(), "colour or line pairs": Iou(),
            "line pairs against the shafts alone": Iou()}
    on_tool, line_pixels, pairs, frames = 0, 0, 0, 0
    for seq in sequences:
        folder = os.path.join(args.dataset, seq)
        for name in sorted(os.listdir(folder)):
            if not name.endswith(".png") or name.count(".") != 1:
                continue
            image_path = os.path.join(folder, name)
            labels = cv2.imread(image_path[:-4] + ".mask.png", cv2.IMREAD_UNCHANGED)
            truth = labels > 0
            lines, n = line_pair_mask(cv2.imread(image_path))
            colour = color_mask(args.endoscale, image_path, work)
            ious["line pairs"].add(lines, truth)
            ious["colour"].add(colour, truth)
            ious["colour or line pairs"].add(lines | colour, truth)
            ious["line pairs against the shafts alone"].add(lines, labels == 1)
            on_tool += int(np.count_nonzero((lines > 0) & truth))
            line_pixels += int(np.count_nonzero(lines))
            pairs += n
            frames += 1
    return {"frames": frames, "pairs": pairs,
            "line-pair pixels on a tool": on_tool / max(1, line_pixels),
            **{f"IoU {k}": v.value() for k, v in ious.items()}}


def measure_frame(args, work):
    truth = np.zeros(cv2.imread(args.truth[0], cv2.IMREAD_GRAYSCALE).shape, bool)
    for t in args.truth:
        truth |= cv2.imread(t, cv2.IMREAD_GRAYSCALE) > 0
    lines, n = line_pair_mask(cv2.imread(args.frame))
    colour = color_mask(args.endoscale, args.frame, work)
    result = {"pairs": n}
    for name, mask in [("line pairs", lines), ("colour", colour), ("colour or line pairs",
                                                                   lines | colour)]:
        iou = Iou()
        iou.add(mask, truth)
        result[f"IoU {name}"] = iou.value()
    return result


def measure_video(args, work):
    capture = cv2.VideoCapture(args.video)
    frames, with_pair, pixels_in_colour, line_pixels, outside_pairs = 0, 0, 0, 0, 0
    image_path = os.path.join(work, "frame.png")
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        frames += 1
        lines, n = line_pair_mask(frame)
        if n == 0:
            continue
        with_pair += 1
        cv2.imwrite(image_path, frame)
        colour = color_mask(args.endoscale, image_path, work) > 0
        pixels_in_colour += int(np.count_nonzero((lines > 0) & colour))
        line_pixels += int(np.count_nonzero(lines))
        count, labels = cv2.connectedComponents(lines)
        for k in range(1, count):
            part = labels == k
            if np.count_nonzero(part & colour) < 0.5 * np.count_nonzero(part):
                outside_pairs += 1
    return {"frames": frames, "frames with a line pair": with_pair,
            "line-pair pixels inside the colour mask": pixels_in_colour / max(1, line_pixels),
            "line-pair regions mostly outside the colour mask": outside_pairs}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--endoscale", required=True, help="the endoscale binary")
    parser.add_argument("--dataset", help="a folder in endoscale synth's layout")
    parser.add_argument("--split", default="test")
    parser.add_argument("--frame", help="an image with truth masks (--truth)")
    parser.add_argument("--truth", nargs="+", help="masks whose non-zero pixels are instruments")
    parser.add_argument("--video", help="a video without truth")
    args = parser.parse_args()
    if not (args.dataset or args.frame or args.video):
        parser.error("give --dataset, --frame with --truth, or --video")
    if args.frame and not args.truth:
        parser.error("--frame needs --truth")
    with tempfile.TemporaryDirectory() as work:
        for given, measure in [(args.dataset, measure_dataset), (args.frame, measure_frame),
                               (args.video, measure_video)]:
            if given:
                print(json.dumps({given: measure(args, work)}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
