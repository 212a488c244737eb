#!/usr/bin/python3
"""The Snakemake workflow on two tiny rendered videos (CTest workflow_local, workflow_slurm).

Two MJPG videos rendered by `endoscale synth` (seeded): `a` with its own calibration beside it
and ground truth, `b` with the config's default calibration and none. Checks the per-video runs,
the evaluation of `a` only, and the summary table and report over both.
  local (default): `snakemake -j 2` with 4 threads per rule in the config, so the command must
    pass --threads 2 (Snakemake scales a rule's threads to the cores it has); then an
    interrupted run (b's summary and last frame's record removed) is resumed: only b's run job
    runs again, and only its missing frame is computed; and a video without calibration is
    refused, named, before any job.
  --slurm: a one-node Slurm cluster on this machine (workflow/tests/slurm_cluster.sh), the
    workflow submitted through workflow/profiles/slurm; every job id it reports must be
    COMPLETED in Slurm. Exit code 77 (skipped) when the cluster cannot be started.
"""

import argparse
import csv
import glob
import json
import math
import os
import pathlib
import re
import shutil
import subprocess
import sys

import cv2

SKIP = 77


def check(condition, message):
    if not condition:
        raise AssertionError(message)


def make_videos(binary, work):
    data = work / "data"
    # Seed 4: at 160x128 the colour masks of seeds 1, 2, 5 and 6 give poses 20-45 deg off, which
    # `run` refuses (inconsistent with the depth network), leaving `a` no metric depth to evaluate.
    subprocess.run([binary, "synth", "--out", data, "--sequences", "2", "--frames", "4", "--size",
                    "160x128", "--seed", "4", "--max-instruments", "1", "--val-fraction", "0",
                    "--test-fraction", "0", "--quiet"], check=True)
    videos = work / "videos"
    videos.mkdir()
    gt = work / "gt" / "a"
    gt.mkdir(parents=True)
    for name, sequence in (("a", "seq_000"), ("b", "seq_001")):
        frames = sorted(glob.glob(str(data / sequence / "[0-9]*[0-9].png")))
        writer = cv2.VideoWriter(str(videos / f"{name}.avi"), cv2.VideoWriter_fourcc(*"MJPG"),
                                 25, (160, 128))
        for f in frames:
            writer.write(cv2.imread(f))
        writer.release()
        if name == "a":  # the ground truth, named as run names a video's frames
            for i, f in enumerate(frames):
                stem = f[:-len(".png")]
                shutil.copy(f"{stem}.depth.tiff", gt / f"frame_{i:06d}.depth.tiff")
                shutil.copy(f"{stem}.json", gt / f"frame_{i:06d}.json")
    shutil.copy(data / "seq_000" / "camera.yaml", videos / "a.yaml")
    return data / "seq_001" / "camera.yaml"


def write_config(work, binary, default_camera, threads):
    path = work / "config.yaml"
    path.write_text(
        f"videos: videos\ncamera: {default_camera}\nground_truth: gt\noutput: out\n"
        f"endoscale: {binary}\nthreads: {threads}\nmem_mb: 1000\nruntime_min: 10\n")
    return path


def snakemake(source, work, config, *extra, check_rc=True):
    command = ["snakemake", "-s", str(source / "workflow" / "Snakefile"), "--configfile",
               str(config), "-d", str(work), "-p", *extra]
    p = subprocess.run(command, capture_output=True, text=True)
    if check_rc and p.returncode != 0:
        raise AssertionError(f"{' '.join(command)}: rc {p.returncode}\n{p.stdout}\n{p.stderr}")
    return p.stdout + p.stderr


def check_outputs(work):
    out = work / "out"
    with (out / "summary.csv").open() as f:
        rows = {r["video"]: r for r in csv.DictReader(f)}
    check(sorted(rows) == ["a", "b"], f"summary.csv rows {sorted(rows)}")
    for name in "ab":
        summary = json.loads((out / "runs" / name / "summary.json").read_text())
        check(int(rows[name]["frames"]) == len(summary["frames"]) == 4,
              f"{name}: {rows[name]['frames']} frames in the table")
        check(int(rows[name]["own_scale"]) == summary["frames_with_scale"], f"{name}: own_scale")
        check(len(list((out / "runs" / name).glob("frame_*.json"))) == 4, f"{name}: 4 records")
    metrics = json.loads((out / "eval" / "a" / "metrics.json").read_text())
    check(math.isclose(float(rows["a"]["abs_rel_median_scaled"]),
                       metrics["median_scaled"]["abs_rel"], rel_tol=1e-3),
          "a: the table's Abs Rel is not eval's")
    check(0 < float(rows["a"]["abs_rel_median_scaled"]) < 0.5, "a: implausible Abs Rel")
    check(rows["b"]["abs_rel_median_scaled"] == "", "b has no ground truth, but was evaluated")
    check(not (out / "eval" / "b").exists(), "b was evaluated")
    check((out / "eval" / "a" / "report.html").stat().st_size > 1000, "a: no eval report")
    page = (out / "report.html").read_text()
    check("href='eval/a/report.html'" in page and "runs/b/summary.csv" in page,
          "report.html does not link the videos' outputs")
    return rows


def run_local(args, work):
    default_camera = make_videos(args.binary, work)
    config = write_config(work, args.binary, default_camera, threads=4)
    log = snakemake(args.source, work, config, "-j", "2")
    check(log.count("--threads 2") == 2 and "--threads 4" not in log,
          "the rule's threads (4, scaled to the 2 cores given) are not what endoscale got")
    rows = check_outputs(work)
    print(f"local: 2 videos run, a evaluated (Abs Rel {rows['a']['abs_rel_median_scaled']})")

    # The folder as a workflow killed during b's last frame leaves it: b's last record, its
    # summary and the table over all videos missing. Only b runs again, only its frame 3.
    b = work / "out" / "runs" / "b"
    (b / "summary.json").unlink()
    (b / "frame_000003.json").unlink()
    for name in ("summary.csv", "summary.md", "report.html"):
        (work / "out" / name).unlink()
    kept = {p: p.stat().st_mtime_ns for p in b.glob("frame_00000[012].*")}
    log = snakemake(args.source, work, config, "-j", "2")
    ran = re.findall(r"wildcards: video=(\w+)", log)
    check(ran == ["b"], f"after b was interrupted, the jobs of {ran} ran")
    check(all(p.stat().st_mtime_ns == t for p, t in kept.items()),
          "--resume recomputed frames that were complete")
    check((b / "frame_000003.json").exists() and (b / "summary.json").exists(),
          "b's missing frame was not computed")
    resumed = json.loads((b / "summary.json").read_text())
    check(resumed["frames_processed"] == 1 and
          [f["resumed"] for f in resumed["frames"]] == [True, True, True, False],
          "b's summary does not say that frames 0-2 were resumed and frame 3 computed")
    check_outputs(work)
    print(f"resume: only b ran again, {len(kept)} files of its complete frames untouched")

    # b without the default calibration: refused, named, before any job.
    no_default = write_config(work, args.binary, "", threads=2)
    log = snakemake(args.source, work, no_default, "-n", "-j", "1", check_rc=False)
    check("b: no calibration: put b.yaml beside the video" in log,
          f"a video without calibration is not named:\n{log}")
    print("a video without calibration: refused, named")
    return 0


def run_slurm(args, work):
    cluster = work / "cluster"
    script = args.source / "workflow" / "tests" / "slurm_cluster.sh"
    p = subprocess.run([str(script), "start", str(cluster)], capture_output=True, text=True)
    if p.returncode == SKIP:
        print(f"skipped: no Slurm cluster here: {p.stderr.strip()}")
        return SKIP
    check(p.returncode == 0, f"slurm_cluster.sh start: rc {p.returncode}\n{p.stderr}")
    os.environ["SLURM_CONF"] = str(cluster / "slurm.conf")
    os.environ.setdefault("USER", "root")  # Snakemake's executor reads it
    try:
        default_camera = make_videos(args.binary, work)
        # The node has the machine's cores; a job asking for more would wait forever.
        config = write_config(work, args.binary, default_camera, threads=min(2, os.cpu_count()))
        log = snakemake(args.source, work, config, "--profile",
                        str(args.source / "workflow" / "profiles" / "slurm"),
                        "--default-resources", "slurm_partition=debug",
                        "--max-status-checks-per-second", "1")
        jobs = re.findall(r"submitted with SLURM jobid (\d+)", log)
        check(len(jobs) == 4, f"{len(jobs)} Slurm jobs (2 runs, 1 eval, 1 summary expected)")
        for job in jobs:
            state = subprocess.run(["scontrol", "show", "job", job], capture_output=True,
                                   text=True).stdout
            check("JobState=COMPLETED" in state, f"Slurm job {job}: {state}")
        rows = check_outputs(work)
        print(f"slurm: jobs {', '.join(jobs)} COMPLETED; 2 videos run, a evaluated "
              f"(Abs Rel {rows['a']['abs_rel_median_scaled']})")
    finally:
        subprocess.run([str(script), "stop", str(cluster)])
    return 0


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--binary", required=True)
    parser.add_argument("--source", required=True, type=pathlib.Path)
    parser.add_argument("--work", required=True, type=pathlib.Path)
    parser.add_argument("--slurm", action="store_true")
    args = parser.parse_args()
    args.binary = str(pathlib.Path(args.binary).resolve())
    args.source = args.source.resolve()
    work = args.work.resolve()
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    if shutil.which("snakemake") is None:
        print("snakemake is not installed (scripts/install-deps.sh)", file=sys.stderr)
        return 1
    rc = run_slurm(args, work) if args.slurm else run_local(args, work)
    if rc == 0:
        print("workflow test: passed")
    return rc


if __name__ == "__main__":
    sys.exit(main())
