#!/usr/bin/env python3
"""Relative-depth speed, C++ against python3-torch eager, on the same weights in one run.

Writes random Monodepth2 weights (src/endoscale/depth/testdata/make_monodepth2_fixture.py),
times PyTorch eager (torch.no_grad, the same thread count) at 320x256, 480x384, 640x512 and the
paper's pair (320x256 + 480x384), runs build/bench/depth_bench on the same files, and prints
the ratios; then measures how far bf16 moves the depth from fp32's.

  /usr/bin/python3 bench/depth_bench.py [--build build] [--threads N] [--repeats R]
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import torch

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "src/endoscale/depth/testdata"))
import make_monodepth2_fixture as md2  # noqa: E402

SIZES = [(320, 256), (480, 384), (640, 512)]


def time_eager(encoder, decoder, size, repeats):
    w, h = size
    x = torch.rand(1, 3, h, w)
    with torch.no_grad():
        for _ in range(2):
            decoder(encoder(x))
        times = []
        for _ in range(repeats):
            t = time.perf_counter()
            decoder(encoder(x))
            times.append(time.perf_counter() - t)
    return 1000 * float(np.median(times))


def depth_of(disp):  # Monodepth2's disp_to_depth, 0.1 .. 100
    return 1.0 / (0.01 + (10 - 0.01) * disp)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--repeats", type=int, default=10)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, md2.__file__, tmp, "--no-export",
                        "--sizes", "640x512"], check=True)
        encoder, decoder = md2.ResnetEncoder(), md2.DepthDecoder()
        enc_state = torch.load(os.path.join(tmp, "zip/encoder.pth"))
        for k in ("height", "width", "use_stereo"):
            enc_state.pop(k)
        encoder.load_state_dict(enc_state)
        decoder.load_state_dict(torch.load(os.path.join(tmp, "zip/depth.pth")))
        encoder.eval()
        decoder.eval()

        eager = {s: time_eager(encoder, decoder, s, args.repeats) for s in SIZES}
        out = subprocess.run(
            [os.path.join(args.build, "bench/depth_bench"), f"--weights={tmp}/zip",
             f"--threads={args.threads}", "--benchmark_format=json"],
            check=True, capture_output=True, text=True).stdout
        cpp = {b["name"].split("/min_time")[0]: b["real_time"] for b in json.loads(out)["benchmarks"]}
        eager_after = {s: time_eager(encoder, decoder, s, args.repeats) for s in SIZES}

        # bf16 against fp32 on the fixture's image, through the endoscale CLI.
        image = os.path.join(tmp, "image_640x512.png")
        maps = {}
        for precision in ("fp32", "bf16"):
            npy = os.path.join(tmp, f"{precision}.npy")
            subprocess.run([os.path.join(args.build, "apps/endoscale/endoscale"), "depth",
                            "--input", image, "--weights", f"{tmp}/zip", "--size", "640x512",
                            "--fuse-size", "480x384", "--precision", precision,
                            "--output", npy], check=True, capture_output=True)
            maps[precision] = np.load(npy)

    # Eager timed before and after the C++ run: the machine is shared, the spread says how much.
    print(f"threads {args.threads}; times in ms (median); PyTorch eager before / after the C++ run")
    print("| input | PyTorch eager | C++ plain | C++ optimized | C++ bf16 | eager / optimized | eager / bf16 |")
    print("|---|---|---|---|---|---|---|")
    for s in SIZES:
        key = f"{s[0]}x{s[1]}"
        e = 0.5 * (eager[s] + eager_after[s])
        p, o, b = (cpp[f"Forward/{v}/{key}"] for v in ("plain", "optimized", "bf16"))
        print(f"| {key} | {eager[s]:.1f} / {eager_after[s]:.1f} | {p:.1f} | {o:.1f} | {b:.1f} | "
              f"{e / o:.2f} | {e / b:.2f} |")
    pair = 0.5 * (eager[SIZES[0]] + eager_after[SIZES[0]] + eager[SIZES[1]] + eager_after[SIZES[1]])
    print(f"| pair 320x256 + 480x384 + fusion | {pair:.1f} (passes only) | "
          f"{cpp['FusedPair/plain']:.1f} | {cpp['FusedPair/optimized']:.1f} | "
          f"{cpp['FusedPair/bf16']:.1f} | {pair / cpp['FusedPair/optimized']:.2f} | "
          f"{pair / cpp['FusedPair/bf16']:.2f} |")
    print(f"guided fusion alone at 480x384 (one core): {cpp['GuidedFusion/480x384']:.2f} ms")
    d32, d16 = depth_of(maps["fp32"]), depth_of(maps["bf16"])
    rel = np.abs(d16 - d32) / d32
    print(f"bf16 vs fp32 (fused pair, random weights): mean |depth change| / depth = "
          f"{100 * rel.mean():.3f} %, 99th percentile {100 * np.percentile(rel, 99):.3f} % "
          f"(bounds the change of Abs Rel against any ground truth)")


if __name__ == "__main__":
    main()
