#!/usr/bin/env python3
"""The speed issue's two ratios, measured in one run on this machine:

1. the whole `endoscale run` per frame with the paper's fusion (320x256 + 480x384): process
   start, model load, segmentation, both passes, fusion, pose and scale, every output (maps,
   PNG, overlay, point cloud, record), divided by python3-torch eager's time for the two
   Monodepth2 passes alone (no I/O, no resizing) on the same weights and frame sizes;
2. the whole `endoscale depth` process at 480x384 on 8 images, per image, divided by eager's
   loop per image at 480x384.

The frames are rendered (`endoscale synth`, 640x512); the weights are the shipped model
(models/monodepth2_synth), loaded into the transcription of Monodepth2's networks that the
parity tests use. Eager is timed before and after the C++ processes (the machine is shared: the
spread says how much). Each C++ process runs with its default precision (auto: bf16 where the
CPU has it), with --precision fp32 and with --precision int8.

  /usr/bin/python3 bench/whole_run_vs_eager.py [--build build] [--frames 16] [--threads N]
      [--repeats 3]
"""
import argparse
import glob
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

PAIR = [(320, 256), (480, 384)]
# int8: the encoder from models/monodepth2_synth/int8_ranges.json (CPUs without bf16).
PRECISIONS = ("auto", "fp32", "int8")


def load_shipped():
    encoder, decoder = md2.ResnetEncoder(), md2.DepthDecoder()
    weights = os.path.join(ROOT, "models/monodepth2_synth")
    state = torch.load(os.path.join(weights, "encoder.pth"), map_location="cpu")
    for k in ("height", "width", "use_stereo"):
        state.pop(k, None)
    encoder.load_state_dict(state)
    decoder.load_state_dict(torch.load(os.path.join(weights, "depth.pth"), map_location="cpu"))
    encoder.eval()
    decoder.eval()
    return encoder, decoder


def eager_ms(encoder, decoder, sizes, frames):
    """Median over `frames` of the passes at `sizes` for one frame, ms (two warm-up frames)."""
    inputs = {s: torch.rand(1, 3, s[1], s[0]) for s in sizes}
    times = []
    with torch.no_grad():
        for i in range(frames + 2):
            t = time.perf_counter()
            for s in sizes:
                decoder(encoder(inputs[s]))
            if i >= 2:
                times.append(time.perf_counter() - t)
    return 1000 * float(np.median(times))


def process_seconds(command):
    t = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True)
    return time.perf_counter() - t


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--frames", type=int, default=16)
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--repeats", type=int, default=3, help="runs of each process (median)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    endoscale = os.path.join(args.build, "apps/endoscale/endoscale")
    encoder, decoder = load_shipped()

    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([endoscale, "synth", "--out", f"{tmp}/data", "--sequences", "1",
                        "--frames", str(args.frames), "--size", "640x512", "--seed", "3",
                        "--quiet"], check=True)
        seq = f"{tmp}/data/seq_000"
        images = sorted(glob.glob(f"{seq}/[0-9][0-9][0-9][0-9][0-9][0-9].png"))
        os.makedirs(f"{tmp}/eight")
        for p in images[:8]:
            os.symlink(p, os.path.join(f"{tmp}/eight", os.path.basename(p)))

        pair_before = eager_ms(encoder, decoder, PAIR, args.frames)
        one_before = eager_ms(encoder, decoder, [PAIR[1]], 8)
        # Each process `--repeats` times, the precisions interleaved, the median kept: on this
        # shared machine one process alone can be 30 % off the next.
        run_all, depth_all = {p: [] for p in PRECISIONS}, {p: [] for p in PRECISIONS}
        for r in range(args.repeats):
            for precision in PRECISIONS:
                run_all[precision].append(process_seconds(
                    [endoscale, "run", "--input", seq, "--camera", f"{seq}/camera.yaml",
                     "--output", f"{tmp}/run_{precision}_{r}", "--fuse-size", "480x384", "--ply",
                     "--threads", str(args.threads), "--precision", precision, "--quiet"]))
                depth_all[precision].append(process_seconds(
                    [endoscale, "depth", "--input", f"{tmp}/eight", "--size", "480x384",
                     "--weights", os.path.join(ROOT, "models/monodepth2_synth"),
                     "--output", f"{tmp}/depth_{precision}_{r}", "--threads", str(args.threads),
                     "--precision", precision]))
        run_s = {p: float(np.median(v)) for p, v in run_all.items()}
        depth_s = {p: float(np.median(v)) for p, v in depth_all.items()}
        pair_after = eager_ms(encoder, decoder, PAIR, args.frames)
        one_after = eager_ms(encoder, decoder, [PAIR[1]], 8)

    pair = 0.5 * (pair_before + pair_after)
    one = 0.5 * (one_before + one_after)
    print(f"threads {args.threads}; {args.frames} rendered 640x512 frames; shipped depth model")
    print(f"PyTorch eager, two passes (320x256 + 480x384) per frame: {pair_before:.1f} / "
          f"{pair_after:.1f} ms (before / after); one 480x384 pass: {one_before:.1f} / "
          f"{one_after:.1f} ms")
    print(f"each process {args.repeats} times, interleaved; the median")
    print("| process | precision | whole process (s) | per frame (ms) | / eager | goal |")
    print("|---|---|---:|---:|---:|---:|")
    for precision in PRECISIONS:
        per = 1000 * run_s[precision] / args.frames
        print(f"| run, fused, every output | {precision} | {run_s[precision]:.2f} | {per:.1f} | "
              f"{per / pair:.2f} | <= 0.6 |")
    for precision in PRECISIONS:
        per = 1000 * depth_s[precision] / 8
        print(f"| depth 480x384, 8 images | {precision} | {depth_s[precision]:.2f} | {per:.1f} | "
              f"{per / one:.2f} | <= 0.8 |")


if __name__ == "__main__":
    main()
