#!/usr/bin/env python3
"""What the Python binding costs per frame, against the C++ call it wraps, measured in one run.

For each call the wall time seen from Python (the array checks and views, the GIL released and
taken back, the record's text parsed into a dict, the result objects) is set against the C++
time the call's own record gives (timings_ms.total: FramePipeline::Process, or the pose
solver), frame by frame on the same frames. The difference is the binding's overhead.

  1. Pipeline.process(image, mask, relative): the masks and maps given, so the C++ work is the
     pose, the scale fit and the metric map alone (the overhead is largest against it);
  2. Pipeline.process(image): the whole path (colour segmenter, the shipped network);
  3. estimate_poses(mask, camera).

Frames are rendered (`endoscale synth`, 640x512 by default, seeded).

  PYTHONPATH=build/python /usr/bin/python3 bench/python_overhead.py \
      [--binary build/apps/endoscale/endoscale] [--frames 30] [--size 640x512]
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
import numpy as np

import endoscale

ROOT = pathlib.Path(__file__).resolve().parents[1]


def render(binary, out, frames, size):
    subprocess.run([binary, "synth", "--out", str(out), "--sequences", "1", "--frames",
                    str(frames), "--size", size, "--seed", "11", "--val-fraction", "0",
                    "--test-fraction", "0", "--quiet"], check=True)
    folder = out / "seq_000"
    stems = sorted(p.name[:-len(".mask.png")] for p in folder.glob("*.mask.png"))
    images = [cv2.imread(str(folder / f"{s}.png")) for s in stems]
    masks = [cv2.imread(str(folder / f"{s}.mask.png"), cv2.IMREAD_UNCHANGED) for s in stems]
    return folder / "camera.yaml", images, masks


def timed(call, cpp_ms_of, items, warmup=2):
    """Per item: (wall ms seen from Python, the C++ ms its record gives)."""
    for item in items[:warmup]:
        call(item)
    walls, cpps = [], []
    for item in items:
        t = time.perf_counter()
        result = call(item)
        walls.append(1e3 * (time.perf_counter() - t))
        cpps.append(cpp_ms_of(result))
    return np.array(walls), np.array(cpps)


def report(name, walls, cpps):
    overhead = walls - cpps
    print(f"{name}: {len(walls)} calls; Python wall median {np.median(walls):.3f} ms, C++ "
          f"{np.median(cpps):.3f} ms; overhead median {np.median(overhead):.3f} ms, p90 "
          f"{np.percentile(overhead, 90):.3f} ms, max {overhead.max():.3f} ms; ratio wall / C++ "
          f"{np.median(walls) / np.median(cpps):.3f}")
    return {"calls": len(walls), "wall_ms_median": float(np.median(walls)),
            "cpp_ms_median": float(np.median(cpps)),
            "overhead_ms_median": float(np.median(overhead)),
            "overhead_ms_p90": float(np.percentile(overhead, 90)),
            "overhead_ms_max": float(overhead.max())}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--binary", default=str(ROOT / "build/apps/endoscale/endoscale"))
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--size", default="640x512")
    ap.add_argument("--json", help="also write the figures here")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        camera_path, images, masks = render(args.binary, pathlib.Path(tmp) / "data", args.frames,
                                            args.size)
        camera = endoscale.Camera.load(str(camera_path))
        print(f"{len(images)} rendered frames at {args.size}; endoscale {endoscale.__version__}; "
              f"{os.cpu_count()} cores")
        figures = {}
        # 1. Given masks and maps: the network's maps made once, beforehand.
        network = endoscale.DepthNetwork()
        relatives = [network.predict(i)[0] for i in images]
        pipeline = endoscale.Pipeline(camera)
        items = list(zip(images, masks, relatives))
        walls, cpps = timed(lambda x: pipeline.process(x[0], mask=x[1], relative=x[2]),
                            lambda r: r.record()["timings_ms"]["total"], items)
        figures["process_given"] = report("process(image, mask, relative)", walls, cpps)
        # 2. The whole path.
        pipeline = endoscale.Pipeline(camera)
        walls, cpps = timed(lambda i: pipeline.process(i),
                            lambda r: r.record()["timings_ms"]["total"], images)
        figures["process_whole"] = report("process(image)", walls, cpps)
        # 3. The pose alone.
        walls, cpps = timed(lambda m: endoscale.estimate_poses(m, camera),
                            lambda p: p.record()["timings_ms"]["pose"], masks)
        figures["estimate_poses"] = report("estimate_poses(mask)", walls, cpps)
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(figures, indent=1) + "\n")


if __name__ == "__main__":
    sys.exit(main())
