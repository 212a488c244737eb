"""The README's Python example runs as written, on a rendered sequence written as a video."""

import re
import shutil
import subprocess
import sys

import cv2

from conftest import SOURCE_DIR


def readme_example() -> str:
    text = (SOURCE_DIR / "README.md").read_text()
    section = text[text.index("## From Python"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_the_readme_example_runs(sequence, tmp_path):
    shutil.copy(sequence.camera_path, tmp_path / "camera.yaml")
    h, w = sequence.frames[0].shape[:2]
    writer = cv2.VideoWriter(str(tmp_path / "endoscope.avi"), cv2.VideoWriter_fourcc(*"MJPG"),
                             25, (w, h))
    assert writer.isOpened()
    for frame in sequence.frames:
        writer.write(frame)
    writer.release()
    (tmp_path / "example.py").write_text(readme_example())
    p = subprocess.run([sys.executable, "example.py"], cwd=tmp_path, capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    # The frames with a scale are printed, with their depth in mm.
    assert lines, "no frame had a scale"
    assert all(re.search(r"eta \d+\.\d{3} median \d+\.\d mm, \d+ points, \d tip", l) for l in lines)
