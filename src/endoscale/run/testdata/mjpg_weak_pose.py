#!/usr/bin/env python3
"""The user-experience issue's MJPG case, fixed: a rendered sequence written as an MJPG video,
as a user would record it, through `run` with every default (the colour segmenter).

On its first frame (synth seed 3, 320x256) the colour mask's straight edges run on past the
shaft's end, and fitted over that run-on the axis was 14 deg off, the tip 57 mm from the
truth, with an uncertainty far smaller: the issue's "tip 58.7 mm from the truth, axis 15.1 deg
off, status ok". Until session 17 the depth network's check flagged it ("inconsistent", no
metric depth on that frame). Since the edges behind an edge-end tip are fitted again behind the
clevis' length (InstrumentPoseOptions::edge_end_refit_margin_mm), the axis is right: the pose
is "ok", the frame's own scale is as good as the later frames' and within 2 sigma of its
reported log_std, the check passes it, and what is left is the tip's place along the axis (the
run-on's end, some 33 mm distal; the script prints it). The later frames' poses stay within
5 mm and 5 deg of the truth.

  mjpg_weak_pose.py ENDOSCALE WORKDIR
"""
import json
import math
import pathlib
import shutil
import subprocess
import sys

import cv2
import numpy as np

exe, work = sys.argv[1], pathlib.Path(sys.argv[2])
shutil.rmtree(work, ignore_errors=True)
work.mkdir(parents=True)
subprocess.run([exe, "synth", "--out", str(work / "data"), "--sequences", "1", "--frames", "3",
                "--size", "320x256", "--seed", "3", "--quiet"], check=True)
seq = work / "data" / "seq_000"
frames = [seq / f"{k:06d}.png" for k in range(3)]
video = work / "endoscope.avi"
writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 25, (320, 256))
assert writer.isOpened(), "this OpenCV cannot write MJPG"
for path in frames:
    writer.write(cv2.imread(str(path)))
writer.release()


def run(out, *extra):
    # fp32 and two threads: the same numbers on every CPU (bf16 is picked where it is fast).
    subprocess.run([exe, "run", "--input", str(video), "--camera", str(seq / "camera.yaml"),
                    "--output", str(out), "--precision", "fp32", "--threads", "2", "--quiet",
                    *extra], check=True)
    return [json.loads((out / f"frame_{k:06d}.json").read_text()) for k in range(3)]


def nearest_truth(instrument, truth_record):
    tip = np.array(instrument["tip_mm"])
    return min(truth_record["instruments"],
               key=lambda t: np.linalg.norm(np.array(t["tip_mm"]) - tip))


def errors(instrument, truth_record):
    tip = np.array(instrument["tip_mm"])
    truth = nearest_truth(instrument, truth_record)
    cos = abs(float(np.dot(instrument["axis_direction"], truth["axis_direction"])))
    return (float(np.linalg.norm(np.array(truth["tip_mm"]) - tip)),
            math.degrees(math.acos(min(1.0, cos))))


truths = [json.loads(p.with_suffix(".json").read_text()) for p in frames]


def scale_log_error(out, k):
    """log(median true z / median metric z) over the pixels both know, as the scale bench."""
    metric = cv2.imread(str(out / f"frame_{k:06d}.depth.tiff"), cv2.IMREAD_UNCHANGED)
    true = cv2.imread(str(seq / f"{k:06d}.depth.tiff"), cv2.IMREAD_UNCHANGED)
    both = (metric > 0) & (true > 0) & (true <= 150)
    return float(np.log(np.median(true[both]) / np.median(metric[both])))


out = work / "checked"
checked = run(out)
first = [i for i in checked[0]["instruments"] if i.get("tip_mm")]
assert len(first) == 1, checked[0]
tip_err, angle = errors(first[0], truths[0])
assert angle < 2, ("the axis is off again", angle)
assert first[0]["status"] == "ok" and checked[0]["status"] == "ok", first[0]
disagreement = first[0]["quality"]["shaft_depth_disagreement"]
assert abs(disagreement) < 0.15, disagreement
# The tip's error lies along the axis: off it, the solved shaft is where the true one is.
d = np.array(first[0]["tip_mm"]) - np.array(nearest_truth(first[0], truths[0])["tip_mm"])
along = float(np.dot(d, first[0]["axis_direction"]))
assert np.linalg.norm(d - along * np.array(first[0]["axis_direction"])) < 3, d
assert checked[0]["scale"]["source"] == "this_frame" and checked[0]["depth_unit"] == "mm"
errors_log = [scale_log_error(out, k) for k in range(3)]
assert abs(errors_log[0]) <= 2 * checked[0]["scale"]["log_std"], (errors_log, checked[0]["scale"])
assert abs(errors_log[0] - errors_log[1]) < 0.02, errors_log
for k in (1, 2):
    solved = [i for i in checked[k]["instruments"] if i.get("tip_mm")]
    assert checked[k]["status"] == "ok" and solved, checked[k]
    for i in solved:
        e, a = errors(i, truths[k])
        assert i["status"] == "ok" and e < 5 and a < 5, (k, i["status"], e, a)

print(f"mjpg-weak-pose: fixed (axis {angle:.2f} deg off, scale's log error {errors_log[0]:+.3f} "
      f"against a reported log_std {checked[0]['scale']['log_std']:.3f}, shaft depth "
      f"disagreement {disagreement:+.3f}; left: the tip {abs(along):.1f} mm off along the axis)")
