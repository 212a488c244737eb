#!/usr/bin/env python3
"""UNet11 speed, C++ against python3-torch eager, on the same random weights in one run.

  /usr/bin/python3 bench/segment_bench.py [--build build] [--threads N] [--repeats R]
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
sys.path.insert(0, os.path.join(ROOT, "src/endoscale/segmentation/testdata"))
import make_unet11_fixture as fixture  # noqa: E402


def time_eager(model, size, repeats):
    w, h = size
    x = torch.rand(1, 3, h, w)
    with torch.no_grad():
        for _ in range(2):
            model(x)
        times = []
        for _ in range(repeats):
            t = time.perf_counter()
            model(x)
            times.append(time.perf_counter() - t)
    return 1000 * float(np.median(times))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, fixture.__file__, tmp], check=True)
        weights = os.path.join(tmp, "unet11_parts_zip.pt")
        model = fixture.UNet11(num_classes=4).eval()
        state = torch.load(weights)["model"]
        model.load_state_dict({k[len("module."):]: v for k, v in state.items()})
        sizes = [(320, 256), (640, 512)]
        before = {s: time_eager(model, s, args.repeats) for s in sizes}
        out = subprocess.run([os.path.join(args.build, "bench/segment_bench"),
                              f"--weights={weights}", f"--threads={args.threads}",
                              "--benchmark_format=json"],
                             check=True, capture_output=True, text=True).stdout
        cpp = {b["name"].split("/min_time")[0]: b["real_time"]
               for b in json.loads(out)["benchmarks"]}
        after = {s: time_eager(model, s, args.repeats) for s in sizes}
    print(f"threads {args.threads}; UNet11 (parts head), ms (median); PyTorch eager before / after")
    print("| input | PyTorch eager | C++ (incl. pre/post-processing) | eager / C++ |")
    print("|---|---|---|---|")
    for s in sizes:
        key = f"{s[0]}x{s[1]}"
        c = cpp[f"Unet11/{key}"]
        e = 0.5 * (before[s] + after[s])
        print(f"| {key} | {before[s]:.1f} / {after[s]:.1f} | {c:.1f} | {e / c:.2f} |")


if __name__ == "__main__":
    main()
