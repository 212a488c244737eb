#!/usr/bin/env python3
"""Does the scale's reported uncertainty cover its error on video as endoscopes record it?

Rendered sequences (`endoscale synth`: random lens distortion, blur, noise, smoke), each written
as a PNG folder and as video at three qualities (FFmpeg's MJPG at its default quality, OpenCV's
own MJPG encoder at quality 10, with 70 % of the former's bytes, FFmpeg's H.264), through
`endoscale run` with the shipped depth model (fp32, two threads) and the chosen segmenter.
For every frame with metric depth, the scale's error is log(median(true z) / median(z)) over
the pixels both know (true z in (0, 150] mm), the frame's own error of the map included: the
scale a user would have needed. It is "within 2 sigma" when its size is at most 2 x the
record's `scale.log_std`.

  bench/scale_uncertainty_coverage.py ENDOSCALE WORKDIR [--sequences N] [--frames N]
                                      [--seeds 1-7 | --seeds 1,3] [--size WxH]
                                      [--segmenter color|lite]

Prints one Markdown row per seed, codec and scale source (this_frame: the frame's own fit,
filtered; carried: no fit of its own, or its fit was an outlier), then the same pooled over the
seeds, with the median error and the median log_std beside the coverage, and the map_log_std
that would have put 90 % of the row's errors within 2 sigma.
"""
import argparse
import json
import pathlib
import shutil
import subprocess

import cv2
import numpy as np
from PIL import Image


def parse_seeds(text):
    seeds = []
    for part in text.split(","):
        first, _, last = part.partition("-")
        seeds.extend(range(int(first), int(last or first) + 1))
    return seeds


parser = argparse.ArgumentParser()
parser.add_argument("endoscale")
parser.add_argument("work", type=pathlib.Path)
parser.add_argument("--sequences", type=int, default=6)
parser.add_argument("--frames", type=int, default=8)
parser.add_argument("--seeds", "--seed", default="1", help="a list: 1-7, or 1,3,5")
parser.add_argument("--size", default="320x256")
parser.add_argument("--segmenter", default="color")
args = parser.parse_args()
width, height = (int(v) for v in args.size.split("x"))

# name, fourcc, file name's end, backend, quality (None: the backend's default)
CODECS = (("MJPG", "MJPG", "mjpg.avi", cv2.CAP_FFMPEG, None),
          ("MJPG q10", "MJPG", "mjpg_q10.avi", cv2.CAP_OPENCV_MJPEG, 10),
          ("H.264", "avc1", "h264.mp4", cv2.CAP_FFMPEG, None))


def write_video(seq, path, fourcc, backend, quality):
    writer = cv2.VideoWriter(str(path), backend, cv2.VideoWriter_fourcc(*fourcc), 25,
                             (width, height))
    assert writer.isOpened(), f"this OpenCV cannot write {fourcc}"
    if quality is not None:
        assert writer.set(cv2.VIDEOWRITER_PROP_QUALITY, quality), "quality not set"
    for k in range(args.frames):
        writer.write(cv2.imread(str(seq / f"{k:06d}.png")))
    writer.release()


def measure_seed(seed, work):
    """{(codec, source): [(error, log_std, own log_std)]} for one seed's sequences."""
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    subprocess.run([args.endoscale, "synth", "--out", str(work / "data"), "--sequences",
                    str(args.sequences), "--frames", str(args.frames), "--size", args.size,
                    "--seed", str(seed), "--quiet"], check=True, stdout=subprocess.DEVNULL)
    rows = {}
    for seq in sorted((work / "data").glob("seq_*")):
        inputs = {"no codec (PNG)": (seq, "{:06d}", "png")}
        for name, fourcc, end, backend, quality in CODECS:
            video = work / f"{seq.name}.{end}"
            write_video(seq, video, fourcc, backend, quality)
            inputs[name] = (video, "frame_{:06d}", end.split(".")[0])
        for codec, (source, stem, folder) in inputs.items():
            out = work / "runs" / seq.name / folder
            # fp32 and two threads: the same numbers on every CPU.
            subprocess.run([args.endoscale, "run", "--input", str(source), "--camera",
                            str(seq / "camera.yaml"), "--output", str(out), "--segmenter",
                            args.segmenter, "--precision", "fp32", "--threads", "2", "--quiet"],
                           check=False)
            for k in range(args.frames):
                record_path = out / (stem.format(k) + ".json")
                depth_path = out / (stem.format(k) + ".depth.tiff")
                if not record_path.exists() or not depth_path.exists():
                    continue
                record = json.loads(record_path.read_text())
                scale = record.get("scale") or {}
                if record.get("depth_unit") != "mm" or "log_std" not in scale:
                    continue
                truth = np.array(Image.open(seq / f"{k:06d}.depth.tiff"), dtype=np.float64)
                z = np.array(Image.open(depth_path), dtype=np.float64)
                known = (truth > 0) & (truth <= 150) & (z > 0)
                if known.sum() < 100:
                    continue
                error = abs(np.log(np.median(truth[known]) / np.median(z[known])))
                # The record's log_std holds --map-log-std; the fit's (or the filter's) own part
                # is what the last column adds to.
                map_log_std = record["settings"]["scale"].get("map_log_std", 0)
                own = np.sqrt(max(0.0, scale["log_std"] ** 2 - map_log_std ** 2))
                rows.setdefault((codec, scale["source"]), []).append(
                    (error, scale["log_std"], own))
    return rows


def print_row(label, codec, source, values):
    e = np.array([v[0] for v in values])
    s = np.array([v[1] for v in values])
    own = np.array([v[2] for v in values])
    # What map_log_std would put 90 % within 2 sigma: sqrt(own^2 + m^2) >= e / 2, for 90 %.
    needed = np.sqrt(np.maximum(0, (e / 2) ** 2 - own ** 2))
    print(f"| {label} | {codec} | {source} | {len(values)} | {100 * np.mean(e <= 2 * s):.0f} % | "
          f"{np.median(e):.3f} | {np.percentile(e, 90):.3f} | {np.median(s):.3f} | "
          f"{np.percentile(needed, 90):.3f} |", flush=True)


seeds = parse_seeds(args.seeds)
pooled = {}
print(f"segmenter {args.segmenter}, seeds {args.seeds}, {args.sequences} sequences of "
      f"{args.frames} frames at {args.size} each")
print("| seed | frames through | scale source | frames | within 2 log_std | median abs log error | "
      "90 % abs log error | median log_std | map_log_std for 90 % |")
print("|---|---|---|---:|---:|---:|---:|---:|---:|")
for seed in seeds:
    rows = measure_seed(seed, args.work / f"seed_{seed}")
    for (codec, source), values in sorted(rows.items()):
        print_row(str(seed), codec, source, values)
        pooled.setdefault((codec, source), []).extend(values)
if len(seeds) > 1:
    for (codec, source), values in sorted(pooled.items()):
        print_row("pooled", codec, source, values)
