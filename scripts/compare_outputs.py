#!/usr/bin/env python3
"""Compares two output folders of endoscale (a demo's, a run's) file by file, timings aside:
what a restructuring must leave byte-identical.
  compare_outputs.py BEFORE AFTER
JSON files are compared as data without their timings ("timings_ms", "mean_stage_ms",
"frames_wall_ms", "total_ms"), the version, and with each folder's own path replaced by a
placeholder; CSV files without their total_ms column; Markdown files without their ms/frame
column; every other file byte for byte. Exits 1 when a file differs or is missing.
"""
import csv
import io
import json
import os
import sys

TIMING_KEYS = {"timings_ms", "mean_stage_ms", "frames_wall_ms", "total_ms", "version"}


def normalise(value, root):
    if isinstance(value, dict):
        return {k: normalise(v, root) for k, v in value.items() if k not in TIMING_KEYS}
    if isinstance(value, list):
        return [normalise(v, root) for v in value]
    if isinstance(value, str):
        return value.replace(root, "<root>")
    return value


def csv_rows(data, root):
    rows = list(csv.reader(io.StringIO(data.decode().replace(root, "<root>"))))
    if not rows or "total_ms" not in rows[0]:
        return rows
    i = rows[0].index("total_ms")
    return [r[:i] + r[i + 1:] for r in rows]


def markdown_rows(data):
    # A table whose last column is a time (its header says "ms"): that column dropped.
    out, timed, in_table = [], False, False
    for line in data.decode().splitlines():
        if not line.startswith("|"):
            in_table = False
            if not line.startswith("total "):
                out.append(line)
            continue
        cells = line.strip().strip("|").split("|")
        if not in_table:
            in_table, timed = True, "ms" in cells[-1]
        out.append("|".join(cells[:-1] if timed else cells))
    return out


def same(path_a, path_b, root_a, root_b):
    a, b = open(path_a, "rb").read(), open(path_b, "rb").read()
    if a == b:
        return True
    if path_a.endswith(".json"):
        return normalise(json.loads(a), root_a) == normalise(json.loads(b), root_b)
    if path_a.endswith(".csv"):
        return csv_rows(a, root_a) == csv_rows(b, root_b)
    if path_a.endswith(".md"):
        return markdown_rows(a) == markdown_rows(b)
    return False


def main():
    root_a, root_b = (os.path.abspath(p) for p in sys.argv[1:3])
    files = differ = 0
    for folder, _, names in os.walk(root_a):
        for name in sorted(names):
            path_a = os.path.join(folder, name)
            path_b = os.path.join(root_b, os.path.relpath(path_a, root_a))
            files += 1
            if not os.path.exists(path_b):
                print("missing:", path_b)
                differ += 1
            elif not same(path_a, path_b, root_a, root_b):
                print("differs:", os.path.relpath(path_a, root_a))
                differ += 1
    extra = sum(len(n) for _, _, n in os.walk(root_b)) - files
    if extra:
        print(f"{extra} more files in {root_b}")
    print(f"compare-outputs: {files - differ} of {files} files the same, timings aside")
    sys.exit(1 if differ or extra else 0)


if __name__ == "__main__":
    main()
