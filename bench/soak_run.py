#!/usr/bin/env python3
"""Soak: many frames through one `endoscale run` process, watching its resident memory and its
open file descriptors (the hardening issue: memory steady within 5 % after warm-up, no
descriptor leak).

The frames are rendered (`endoscale synth`, seeded) and cycled into an MJPG video of --frames
frames; `run` takes it whole (the colour segmenter, the shipped network at --network-size, every
output but point clouds), while this script samples /proc/<pid>/status (VmRSS) and
/proc/<pid>/fd every --every seconds. Warm-up: the first --warmup fraction of the frames.

  /usr/bin/python3 bench/soak_run.py [--binary build/apps/endoscale/endoscale] [--frames 5000]
      [--size 128x96] [--network-size 128x96] [--json OUT]
"""
import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import cv2

ROOT = pathlib.Path(__file__).resolve().parents[1]


def rss_kib(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


def open_fds(pid):
    return len(os.listdir(f"/proc/{pid}/fd"))


def frames_done(out):
    return sum(1 for p in os.scandir(out) if p.name.endswith(".json") and p.name != "summary.json")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--binary", default=str(ROOT / "build/apps/endoscale/endoscale"))
    ap.add_argument("--frames", type=int, default=5000)
    ap.add_argument("--size", default="128x96")
    ap.add_argument("--network-size", default="128x96")
    ap.add_argument("--every", type=float, default=0.5)
    ap.add_argument("--warmup", type=float, default=0.1)
    ap.add_argument("--json")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        subprocess.run([args.binary, "synth", "--out", str(tmp / "data"), "--sequences", "1",
                        "--frames", "24", "--size", args.size, "--seed", "9", "--val-fraction", "0",
                        "--test-fraction", "0", "--quiet"], check=True)
        seq = tmp / "data" / "seq_000"
        images = [cv2.imread(str(p)) for p in sorted(seq.glob("[0-9]*[0-9].png"))]
        h, w = images[0].shape[:2]
        video = tmp / "soak.avi"
        writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 25, (w, h))
        for i in range(args.frames):
            # Forwards then backwards: the scene moves smoothly, as a video's does.
            k = i % (2 * len(images) - 2)
            writer.write(images[k if k < len(images) else 2 * len(images) - 2 - k])
        writer.release()
        out = tmp / "out"
        cmd = [args.binary, "run", "--input", str(video), "--camera", str(seq / "camera.yaml"),
               "--output", str(out), "--size", args.network_size, "--quiet"]
        start = time.monotonic()
        p = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
        samples = []  # (seconds, frames done, rss KiB, fds)
        while p.poll() is None:
            try:
                samples.append((time.monotonic() - start, frames_done(out) if out.exists() else 0,
                                rss_kib(p.pid), open_fds(p.pid)))
            except (FileNotFoundError, ProcessLookupError):
                break
            time.sleep(args.every)
        stderr = p.stderr.read()
        wall = time.monotonic() - start
        if p.returncode != 0:
            sys.exit(f"run failed (rc {p.returncode}): {stderr}")
        done = frames_done(out)
    warm = [s for s in samples if s[1] >= args.warmup * args.frames and s[1] < done]
    if len(warm) < 3:
        sys.exit("too few samples after warm-up: lengthen the run")
    rss = [s[2] for s in warm]
    fds = [s[3] for s in warm]
    first, last = rss[0], rss[-1]
    figures = {
        "frames": done, "wall_s": wall, "ms_per_frame": 1e3 * wall / done,
        "samples_after_warmup": len(warm),
        "rss_mib_after_warmup": {"first": first / 1024, "last": last / 1024,
                                 "min": min(rss) / 1024, "max": max(rss) / 1024},
        "rss_growth_after_warmup": last / first - 1,
        "rss_spread_after_warmup": max(rss) / min(rss) - 1,
        "fds_after_warmup": {"min": min(fds), "max": max(fds), "first": fds[0], "last": fds[-1]},
        "peak_rss_mib": max(s[2] for s in samples) / 1024,
    }
    print(f"{done} frames at {args.size} (network {args.network_size}) in {wall:.1f} s "
          f"({figures['ms_per_frame']:.1f} ms/frame); after warm-up ({len(warm)} samples): RSS "
          f"{first / 1024:.1f} -> {last / 1024:.1f} MiB (min {min(rss) / 1024:.1f}, max "
          f"{max(rss) / 1024:.1f}: spread {100 * figures['rss_spread_after_warmup']:.2f} %), "
          f"open descriptors {min(fds)}..{max(fds)} (first {fds[0]}, last {fds[-1]})")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(figures, indent=1) + "\n")
    steady = figures["rss_spread_after_warmup"] <= 0.05 and fds[-1] <= fds[0]
    print("steady: memory within 5 % and no descriptor leak" if steady else "NOT STEADY")
    return 0 if steady else 1


if __name__ == "__main__":
    sys.exit(main())
