#!/usr/bin/env python3
"""Merges datasets written by `endoscale synth` into one, in the same layout, so that one
`train depth` / `train seg` / `eval` run reads scenes rendered with different options (looks,
camera motions, tubes). Each sequence keeps its split; it is linked (not copied) into OUT as
d<k>_<name>, k the input's position, so that names from different inputs cannot clash.

    scripts/merge_synth.py --out OUT DATASET [DATASET ...]

Fails, naming the input, if a folder has no splits.json, if the inputs differ in frames per
sequence, or if OUT exists and is not empty.
"""
import argparse
import json
import os
import sys


def fail(message):
    sys.exit(f"merge_synth: {message}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, help="new dataset folder (empty or absent)")
    parser.add_argument("datasets", nargs="+", help="folders written by endoscale synth")
    args = parser.parse_args()
    if os.path.exists(args.out) and os.listdir(args.out):
        fail(f"--out {args.out}: exists and is not empty")
    merged = {"train": [], "val": [], "test": [], "merged_from": []}
    frames = None
    for k, folder in enumerate(args.datasets):
        splits_path = os.path.join(folder, "splits.json")
        if not os.path.isfile(splits_path):
            fail(f"{folder}: no splits.json (not a dataset written by endoscale synth)")
        with open(splits_path) as f:
            splits = json.load(f)
        n = splits.get("frames_per_sequence")
        if frames is not None and n != frames:
            fail(f"{folder}: {n} frames per sequence, the first dataset has {frames}")
        frames = n
        merged["merged_from"].append({
            "dataset": os.path.abspath(folder),
            "seed": splits.get("seed"),
            "rendered_with": splits.get("rendered_with"),  # absent from older datasets
            "prefix": f"d{k}_",
        })
        for split in ("train", "val", "test"):
            for name in splits.get(split, []):
                source = os.path.join(folder, name)
                if not os.path.isdir(source):
                    fail(f"{folder}: splits.json lists {name}, which is not a folder there")
                merged[split].append((k, name, os.path.abspath(source)))
    os.makedirs(args.out, exist_ok=True)
    out = {"frames_per_sequence": frames, "merged_from": merged["merged_from"]}
    for split in ("train", "val", "test"):
        out[split] = []
        for k, name, source in merged[split]:
            new_name = f"d{k}_{name}"
            os.symlink(source, os.path.join(args.out, new_name))
            out[split].append(new_name)
    with open(os.path.join(args.out, "splits.json"), "w") as f:
        json.dump(out, f, indent=1, sort_keys=True)
    print(f"merge_synth: {sum(len(out[s]) for s in ('train', 'val', 'test'))} sequences "
          f"({len(out['train'])} train, {len(out['val'])} val, {len(out['test'])} test) "
          f"from {len(args.datasets)} datasets into {args.out}")


if __name__ == "__main__":
    main()
