#!/usr/bin/env python3
"""Monodepth2 training throughput (samples/s), C++ (`train depth`'s step) against the same step
in python3-torch eager (src/endoscale/train/testdata/monodepth2_reference.py), in one run,
alternating C++ and PyTorch `--rounds` times so that the machine's load hits both alike.

  /usr/bin/python3 bench/train_depth_bench.py [--build build] [--size 320x256] [--batch 4]
                                              [--steps 3] [--rounds 2] [--threads N]
"""
import argparse
import os
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REFERENCE = os.path.join(ROOT, "src/endoscale/train/testdata/monodepth2_reference.py")


def rate(command):
    out = subprocess.run(command, check=True, capture_output=True, text=True).stdout
    return float(re.search(r"samples_per_second ([0-9.]+)", out).group(1))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--size", default="320x256")
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    args = ap.parse_args()
    w, h = args.size.split("x")
    cpp = [os.path.join(args.build, "bench", "train_depth_bench"), "--width", w, "--height", h,
           "--batch", str(args.batch), "--steps", str(args.steps), "--threads", str(args.threads)]
    py = [sys.executable, REFERENCE, "bench", "--size", args.size, "--batch", str(args.batch),
          "--steps", str(args.steps), "--threads", str(args.threads)]
    cpp_rates, py_rates = [], []
    for _ in range(args.rounds):
        cpp_rates.append(rate(cpp))
        py_rates.append(rate(py))
    best_cpp, best_py = max(cpp_rates), max(py_rates)
    print(f"Monodepth2 training step at {args.size}, batch {args.batch}, {args.threads} threads, "
          f"best of {args.rounds} rounds of {args.steps} steps")
    print("| | samples/s | rounds |")
    print("|---|---|---|")
    print(f"| C++ (LibTorch) | {best_cpp:.3f} | {', '.join(f'{r:.3f}' for r in cpp_rates)} |")
    print(f"| python3-torch eager | {best_py:.3f} | {', '.join(f'{r:.3f}' for r in py_rates)} |")
    print(f"C++ / PyTorch: {best_cpp / best_py:.2f}x")


if __name__ == "__main__":
    main()
