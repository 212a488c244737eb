#!/usr/bin/env python3
"""The user-experience issue's MJPG case, flagged: a rendered sequence written as an MJPG video,
as a user would record it, through `run` with every default (the colour segmenter).

On its first frame (synth seed 3, 320x256) the colour mask takes in a shadow and the solver puts
the tip some 57 mm from the truth, the axis 14 deg off, with its uncertainty far smaller than
that: the issue's "tip 58.7 mm from the truth, axis 15.1 deg off, status ok". The depth network
sees that shaft tilted otherwise, so `run` now reports it "inconsistent" and gives the frame no
metric depth rather than a wrong one; the later frames' poses, within 5 mm and 5 deg of the
truth, stay "ok". With --max-shaft-disagreement 0 (no check) the wrong pose is "ok" again,
which is what shows that the check is what flags it.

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


def errors(instrument, truth_record):
    tip = np.array(instrument["tip_mm"])
    truth = min(truth_record["instruments"],
                key=lambda t: np.linalg.norm(np.array(t["tip_mm"]) - tip))
    cos = abs(float(np.dot(instrument["axis_direction"], truth["axis_direction"])))
    return (float(np.linalg.norm(np.array(truth["tip_mm"]) - tip)),
            math.degrees(math.acos(min(1.0, cos))))


truths = [json.loads(p.with_suffix(".json").read_text()) for p in frames]
checked = run(work / "checked")
first = [i for i in checked[0]["instruments"] if i.get("tip_mm")]
assert len(first) == 1, checked[0]
tip_err, angle = errors(first[0], truths[0])
assert tip_err > 20 and angle > 8, ("the case is no longer a gross error", tip_err, angle)
assert first[0]["status"] == "inconsistent", first[0]
assert "depth network contradicts" in first[0]["reason"], first[0]["reason"]
disagreement = first[0]["quality"]["shaft_depth_disagreement"]
assert abs(disagreement) > 0.15, disagreement
assert checked[0]["status"] == "inconsistent", checked[0]["status"]
# No scale yet (the first frame): relative depth only, no metric depth written.
assert checked[0]["scale"]["source"] == "none" and checked[0]["depth_unit"] == "relative"
assert not (work / "checked" / "frame_000000.depth.tiff").exists()
for k in (1, 2):
    solved = [i for i in checked[k]["instruments"] if i.get("tip_mm")]
    assert checked[k]["status"] == "ok" and solved, checked[k]
    for i in solved:
        e, a = errors(i, truths[k])
        assert i["status"] == "ok" and e < 5 and a < 5, (k, i["status"], e, a)

unchecked = run(work / "unchecked", "--max-shaft-disagreement", "0")
assert unchecked[0]["instruments"][0]["status"] == "ok", unchecked[0]["instruments"][0]
print(f"mjpg-weak-pose: flagged (tip {tip_err:.1f} mm and axis {angle:.1f} deg off, "
      f"shaft depth disagreement {disagreement:+.3f})")
