#!/usr/bin/env python3
"""Does the scale's reported uncertainty cover its error on video as endoscopes record it?

Rendered sequences (`endoscale synth`: random lens distortion, blur, noise, smoke), each written
as a PNG folder, an MJPG video and an H.264 video, through `endoscale run` with the shipped
depth model (fp32, two threads) and the chosen segmenter. For every frame with metric depth, the
scale's error is log(median(true z) / median(z)) over the pixels both know (true z in (0, 150]
mm), the frame's own error of the map included: the scale a user would have needed. It is
"within 2 sigma" when its size is at most 2 x the record's `scale.log_std`.

  bench/scale_uncertainty_coverage.py ENDOSCALE WORKDIR [--sequences N] [--frames N]
                                      [--seed S] [--size WxH] [--segmenter color|lite]

Prints one Markdown row per codec and scale source (this_frame: the frame's own fit, filtered;
carried: no fit of its own), with the median error and the median log_std beside the coverage.
"""
import argparse
import json
import pathlib
import shutil
import subprocess

import cv2
import numpy as np
from PIL import Image

parser = argparse.ArgumentParser()
parser.add_argument("endoscale")
parser.add_argument("work", type=pathlib.Path)
parser.add_argument("--sequences", type=int, default=6)
parser.add_argument("--frames", type=int, default=8)
parser.add_argument("--seed", type=int, default=1)
parser.add_argument("--size", default="320x256")
parser.add_argument("--segmenter", default="color")
args = parser.parse_args()

shutil.rmtree(args.work, ignore_errors=True)
args.work.mkdir(parents=True)
subprocess.run([args.endoscale, "synth", "--out", str(args.work / "data"), "--sequences",
                str(args.sequences), "--frames", str(args.frames), "--size", args.size,
                "--seed", str(args.seed), "--quiet"], check=True, stdout=subprocess.DEVNULL)
width, height = (int(v) for v in args.size.split("x"))


def write_video(seq, path, fourcc):
    writer = cv2.VideoWriter(str(path), cv2.CAP_FFMPEG, cv2.VideoWriter_fourcc(*fourcc), 25,
                             (width, height))
    assert writer.isOpened(), f"this OpenCV cannot write {fourcc}"
    for k in range(args.frames):
        writer.write(cv2.imread(str(seq / f"{k:06d}.png")))
    writer.release()


rows = {}
for seq in sorted((args.work / "data").glob("seq_*")):
    inputs = {"no codec (PNG)": (seq, "{:06d}")}
    for name, fourcc, suffix in (("MJPG", "MJPG", ".avi"), ("H.264", "avc1", ".mp4")):
        video = args.work / f"{seq.name}{suffix}"
        write_video(seq, video, fourcc)
        inputs[name] = (video, "frame_{:06d}")
    for codec, (source, stem) in inputs.items():
        out = args.work / "runs" / seq.name / codec.split()[0]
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
            # The record's log_std holds --map-log-std; the fit's (or the filter's) own part is
            # what the last column adds to.
            map_log_std = record["settings"]["scale"].get("map_log_std", 0)
            own = np.sqrt(max(0.0, scale["log_std"] ** 2 - map_log_std ** 2))
            rows.setdefault((codec, scale["source"]), []).append((error, scale["log_std"], own))

print(f"segmenter {args.segmenter}, seed {args.seed}, {args.sequences} sequences of "
      f"{args.frames} frames at {args.size}")
print("| frames through | scale source | frames | within 2 log_std | median abs log error | "
      "90 % abs log error | median log_std | map_log_std for 90 % |")
print("|---|---|---:|---:|---:|---:|---:|---:|")
for (codec, source), values in sorted(rows.items()):
    e = np.array([v[0] for v in values])
    s = np.array([v[1] for v in values])
    own = np.array([v[2] for v in values])
    # What map_log_std would put 90 % within 2 sigma: sqrt(own^2 + m^2) >= e / 2, for 90 %.
    needed = np.sqrt(np.maximum(0, (e / 2) ** 2 - own ** 2))
    print(f"| {codec} | {source} | {len(values)} | {100 * np.mean(e <= 2 * s):.0f} % | "
          f"{np.median(e):.3f} | {np.percentile(e, 90):.3f} | {np.median(s):.3f} | "
          f"{np.percentile(needed, 90):.3f} |")
