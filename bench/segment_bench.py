#!/usr/bin/env python3
"""The segmentation networks' speed (UNet11, UNet16, AlbuNet, LinkNet34; parts head), C++ in
fp32 and bf16 against python3-torch eager (fp32) on the same random weights, in one run: eager
is timed before and after the C++ runs, on this machine as it is at that moment.

  /usr/bin/python3 bench/segment_bench.py [--build build] [--threads N] [--repeats R]
                                           [--networks unet11,linknet34]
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
import make_ternaus_fixtures as fixture  # noqa: E402

SIZES = [(320, 256), (640, 512)]
# network -> (fixture file, model of the fixture script)
NETWORKS = {
    "unet11": ("unet11_parts_zip.pt", lambda: fixture.UNet11(num_classes=4)),
    "unet16": ("unet16_parts_zip.pt", lambda: fixture.UNet16(num_classes=4)),
    "albunet": ("albunet_parts_zip.pt", lambda: fixture.AlbuNet(num_classes=4)),
    "linknet34": ("linknet34_parts_zip.pt", lambda: fixture.LinkNet34(num_classes=4)),
}


def time_eager(model, size, repeats):
    w, h = size
    x = torch.rand(1, 3, h, w)
    with torch.no_grad():
        model(x)
        times = []
        for _ in range(repeats):
            t = time.perf_counter()
            model(x)
            times.append(time.perf_counter() - t)
    return 1000 * float(np.median(times))


def time_cpp(build, network, weights, threads, bf16):
    command = [os.path.join(build, "bench/segment_bench"), f"--network={network}",
               f"--weights={weights}", f"--threads={threads}", "--benchmark_format=json"]
    if bf16:
        command.append("--bf16")
    out = subprocess.run(command, check=True, capture_output=True, text=True).stdout
    return {b["name"].split("/min_time")[0]: b["real_time"] for b in json.loads(out)["benchmarks"]}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--networks", default=",".join(NETWORKS))
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, fixture.__file__, tmp], check=True)
        for network in args.networks.split(","):
            file, make = NETWORKS[network]
            weights = os.path.join(tmp, file)
            model = make().eval()
            state = torch.load(weights)["model"]
            model.load_state_dict({k[len("module."):]: v for k, v in state.items()})
            before = {s: time_eager(model, s, args.repeats) for s in SIZES}
            fp32 = time_cpp(args.build, network, weights, args.threads, False)
            bf16 = time_cpp(args.build, network, weights, args.threads, True)
            after = {s: time_eager(model, s, args.repeats) for s in SIZES}
            for s in SIZES:
                key = f"{s[0]}x{s[1]}"
                e = 0.5 * (before[s] + after[s])
                c32 = fp32[f"{network}/{key}"]
                c16 = bf16[f"{network}/{key}/bf16"]
                rows.append(f"| {network} | {key} | {before[s]:.1f} / {after[s]:.1f} | {c32:.1f} | "
                            f"{e / c32:.2f} | {c16:.1f} | {e / c16:.2f} |")
    print(f"threads {args.threads}; parts head, ms a frame (median); PyTorch eager (fp32) before / "
          "after the C++ runs; C++ includes resizing, normalisation and the arg max")
    print("| network | input | PyTorch eager | C++ fp32 | eager / C++ fp32 | C++ bf16 | "
          "eager / C++ bf16 |")
    print("|---|---|---|---|---|---|---|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
