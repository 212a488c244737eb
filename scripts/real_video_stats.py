#!/usr/bin/env python3
"""Runs `endoscale run` on a real video (or folder of frames) and writes per-frame statistics.

Real endoscope video has no ground truth, so what can be measured is whether each frame gets a
solved instrument and metric depth, and, for a static camera, how steady the scale and the
scene's depth stay over time. This script measures exactly that from the records `run` writes:

    scripts/real_video_stats.py --endoscale build/apps/endoscale/endoscale \\
        --input video.mp4 --camera camera.yaml --radius-mm 4.0 --output /tmp/out [-- run options]

It writes OUT/real_stats.csv (one row per frame), OUT/real_stats.json (the totals) and
OUT/contact_sheet.html (every n-th overlay, to look at locally: it shows the real frames, so
never commit it). Only the standard library is needed.
"""
import argparse
import csv
import json
import math
import pathlib
import statistics
import subprocess
import sys


def coefficient_of_variation(values):
    if len(values) < 2:
        return None
    mean = statistics.fmean(values)
    return statistics.pstdev(values) / mean if mean > 0 else None


def frame_rows(out_dir):
    rows = []
    for path in sorted(out_dir.rglob("*.json")):
        if path.name in ("summary.json", "real_stats.json"):
            continue
        record = json.loads(path.read_text())
        if "frame" not in record:
            continue
        solved = [i for i in record.get("instruments", []) if i.get("status") == "ok"]
        fills = [i.get("quality", {}).get("silhouette_fill", 0.0) for i in solved]
        scale = record.get("scale", {})
        depth = record.get("depth_mm", {})
        rows.append({
            "frame": record["frame"],
            "status": record.get("status", ""),
            "instruments_found": len(record.get("instruments", [])),
            "instruments_solved": len(solved),
            "best_silhouette_fill": max(fills) if fills else "",
            "scale_source": scale.get("source", "none"),
            "eta": scale.get("eta", ""),
            "scale_log_std": scale.get("log_std", ""),
            "median_depth_mm": depth.get("median", ""),
            "p10_depth_mm": depth.get("p10", ""),
            "p90_depth_mm": depth.get("p90", ""),
            "reason": record.get("reason", ""),
            "overlay": str(path.with_name(record["frame"].split("/")[-1] + ".overlay.png")
                           .relative_to(out_dir)),
        })
    return rows


def totals(rows, plausible_mm):
    n = len(rows)
    own = [r for r in rows if r["scale_source"] == "this_frame"]
    metric = [r for r in rows if r["median_depth_mm"] != ""]
    medians = [r["median_depth_mm"] for r in metric]
    etas = [r["eta"] for r in metric]
    lo, hi = plausible_mm
    return {
        "frames": n,
        "frames_with_solved_instrument": sum(r["instruments_solved"] > 0 for r in rows),
        "frames_with_own_scale": len(own),
        "frames_with_metric_depth": len(metric),
        "fraction_with_metric_depth": len(metric) / n if n else 0.0,
        "scale_cv": coefficient_of_variation(etas),
        "median_depth_cv": coefficient_of_variation(medians),
        "median_depth_mm": statistics.median(medians) if medians else None,
        "median_depth_range_mm": [min(medians), max(medians)] if medians else None,
        "frames_with_plausible_depth": sum(lo <= m <= hi for m in medians),
        "plausible_range_mm": [lo, hi],
    }


def write_contact_sheet(out_dir, rows, every):
    cells = []
    for r in rows[::every]:
        depth = r["median_depth_mm"]
        caption = "{} {} {}".format(r["frame"], r["scale_source"],
                                    "{:.0f} mm".format(depth) if depth != "" else "no depth")
        cells.append('<figure><img src="{}" width="320"><figcaption>{}</figcaption></figure>'
                     .format(r["overlay"], caption))
    html = ("<!doctype html><meta charset=utf-8><title>contact sheet</title>"
            "<style>figure{display:inline-block;margin:2px;font:11px sans-serif}</style>"
            + "".join(cells))
    (out_dir / "contact_sheet.html").write_text(html)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--endoscale", required=True, help="the endoscale executable")
    parser.add_argument("--input", required=True)
    parser.add_argument("--camera", required=True)
    parser.add_argument("--radius-mm", required=True, type=float)
    parser.add_argument("--output", required=True)
    parser.add_argument("--plausible-mm", nargs=2, type=float, default=[25.0, 150.0],
                        help="a median scene depth in this range counts as plausible")
    parser.add_argument("--sheet-every", type=int, default=8, help="overlays in the sheet")
    parser.add_argument("--no-run", action="store_true", help="only read an existing output")
    parser.add_argument("run_options", nargs="*", help="after --: passed on to run")
    args = parser.parse_args()
    out_dir = pathlib.Path(args.output)
    if not args.no_run:
        command = [args.endoscale, "run", "--input", args.input, "--camera", args.camera,
                   "--radius-mm", str(args.radius_mm), "--output", str(out_dir), "--quiet",
                   *args.run_options]
        code = subprocess.run(command).returncode
        if code not in (0, 1):  # 1: some frames failed, which is what is measured here
            sys.exit("endoscale run failed with exit code {}".format(code))
    rows = frame_rows(out_dir)
    if not rows:
        sys.exit("{}: no frame records".format(out_dir))
    with open(out_dir / "real_stats.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0].keys()))
        writer.writeheader()
        writer.writerows(rows)
    result = totals(rows, args.plausible_mm)
    (out_dir / "real_stats.json").write_text(json.dumps(result, indent=2) + "\n")
    write_contact_sheet(out_dir, rows, max(1, args.sheet_every))
    for key, value in result.items():
        if isinstance(value, float) and math.isfinite(value):
            value = round(value, 4)
        print("{}: {}".format(key, value))
    print("per frame: {}".format(out_dir / "real_stats.csv"))
    print("contact sheet (real frames: look, never commit): {}".format(
        out_dir / "contact_sheet.html"))


if __name__ == "__main__":
    main()
