"""Fixtures of the Python module's tests: the endoscale binary the CLI references come from,
and a small rendered sequence (endoscale synth, seeded) with its calibration, masks and true
depth. CTest sets ENDOSCALE_BINARY and PYTHONPATH (python/CMakeLists.txt)."""

import os
import pathlib
import subprocess

import cv2
import numpy as np
import pytest

SOURCE_DIR = pathlib.Path(os.environ.get("ENDOSCALE_SOURCE_DIR",
                                         pathlib.Path(__file__).resolve().parents[2]))


@pytest.fixture(scope="session")
def binary() -> str:
    path = os.environ.get("ENDOSCALE_BINARY", str(SOURCE_DIR / "build/apps/endoscale/endoscale"))
    assert os.access(path, os.X_OK), f"{path}: the endoscale binary is not built"
    return path


def run_cli(binary, *args):
    """Runs `endoscale args...`; fails the test with its stderr when it fails."""
    p = subprocess.run([binary, *map(str, args)], capture_output=True, text=True)
    assert p.returncode == 0, f"endoscale {' '.join(map(str, args))}: rc {p.returncode}\n{p.stderr}"
    return p


class Sequence:
    """A rendered sequence: frames (BGR), masks (labels), true depth (mm), the calibration."""

    def __init__(self, folder: pathlib.Path):
        self.folder = folder
        self.camera_path = folder / "camera.yaml"
        self.stems = sorted(p.name[:-len(".mask.png")] for p in folder.glob("*.mask.png"))
        self.frames = [cv2.imread(str(folder / f"{s}.png")) for s in self.stems]
        self.masks = [cv2.imread(str(folder / f"{s}.mask.png"), cv2.IMREAD_UNCHANGED)
                      for s in self.stems]
        self.depths = [cv2.imread(str(folder / f"{s}.depth.tiff"), cv2.IMREAD_UNCHANGED)
                       for s in self.stems]


@pytest.fixture(scope="session")
def sequence(binary, tmp_path_factory) -> Sequence:
    out = tmp_path_factory.mktemp("synth")
    run_cli(binary, "synth", "--out", out / "data", "--sequences", 1, "--frames", 4, "--size",
            "320x256", "--seed", 3, "--max-instruments", 2, "--val-fraction", 0,
            "--test-fraction", 0, "--quiet")
    seq = Sequence(out / "data" / "seq_000")
    # The frames alone, as `run` takes them: a folder of images.
    frames = out / "frames"
    frames.mkdir()
    for stem, image in zip(seq.stems, seq.frames):
        cv2.imwrite(str(frames / f"{stem}.png"), image)
    seq.frames_dir = frames
    assert len(seq.stems) == 4 and all(f is not None for f in seq.frames)
    return seq
