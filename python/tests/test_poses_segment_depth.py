"""estimate_poses, segment and DepthNetwork against the CLI's outputs on the same inputs."""

import json

import cv2
import numpy as np
import pytest

import endoscale
from conftest import SOURCE_DIR, run_cli


def test_estimate_poses_gives_the_pose_commands_record(binary, sequence, tmp_path):
    camera = endoscale.Camera.load(str(sequence.camera_path))
    for i, stem in enumerate(sequence.stems[:2]):
        mask_path = sequence.folder / f"{stem}.mask.png"
        image_path = sequence.folder / f"{stem}.png"
        for with_image in (False, True):
            args = ["pose", "--mask", mask_path, "--camera", sequence.camera_path, "--json",
                    tmp_path / "pose.json"]
            if with_image:
                args += ["--image", image_path]
            run_cli(binary, *args)
            cli = json.loads((tmp_path / "pose.json").read_text())
            poses = endoscale.estimate_poses(sequence.masks[i], camera,
                                             image=sequence.frames[i] if with_image else None)
            assert poses.status == cli["status"] and poses.reason == cli["reason"]
            assert [p.record() for p in poses] == cli["instruments"]
            assert poses.record()["instruments"] == cli["instruments"]


def test_instruments_hold_the_pose_in_mm(sequence):
    camera = endoscale.Camera.load(str(sequence.camera_path))
    truth = json.loads((sequence.folder / f"{sequence.stems[0]}.json").read_text())
    poses = endoscale.estimate_poses(sequence.masks[0], camera)
    assert poses.status == "ok"
    solved = [p for p in poses if p.status == "ok" and p.tip_mm is not None]
    assert solved
    for p in solved:
        assert p.axis_direction.shape == (3,)
        assert np.linalg.norm(p.axis_direction) == pytest.approx(1)
        assert p.edges_px.shape == (2, 3)
        assert p.tip_px.shape == (2,)
        assert "direction_std_deg" in p.quality
        # Some true instrument is within a few mm of the solved tip (synth's ground truth).
        nearest = min(np.linalg.norm(p.tip_mm - np.array(t["tip_mm"]))
                      for t in truth["instruments"])
        assert nearest < 3.0


def test_a_bool_mask_is_a_binary_mask(sequence):
    camera = endoscale.Camera.load(str(sequence.camera_path))
    as_bool = endoscale.estimate_poses(sequence.masks[0] > 0, camera)
    as_bytes = endoscale.estimate_poses(np.where(sequence.masks[0] > 0, 255, 0).astype(np.uint8),
                                        camera)
    assert [p.record() for p in as_bool] == [p.record() for p in as_bytes]


@pytest.mark.parametrize("name", ["color", "lite"])
def test_segment_gives_the_segment_commands_mask(binary, sequence, tmp_path, name):
    image_path = sequence.folder / f"{sequence.stems[0]}.png"
    run_cli(binary, "segment", "--input", image_path, "--output", tmp_path / "m.png",
            "--segmenter", name)
    cli = cv2.imread(str(tmp_path / "m.png"), cv2.IMREAD_UNCHANGED)
    mask = endoscale.segment(sequence.frames[0], segmenter=name)
    assert mask.dtype == np.uint8 and mask.shape == sequence.frames[0].shape[:2]
    np.testing.assert_array_equal(mask, cli)
    np.testing.assert_array_equal(endoscale.Segmenter(name).segment(sequence.frames[0]), cli)


@pytest.mark.parametrize("fuse", [None, (480, 384)])
def test_depth_network_gives_the_depth_commands_map(binary, sequence, tmp_path, fuse):
    image_path = sequence.folder / f"{sequence.stems[0]}.png"
    weights = str(SOURCE_DIR / "models/monodepth2_synth")
    args = ["depth", "--input", image_path, "--weights", weights, "--output", tmp_path / "d.tiff"]
    if fuse:
        args += ["--fuse-size", f"{fuse[0]}x{fuse[1]}"]
    run_cli(binary, *args)
    cli = cv2.imread(str(tmp_path / "d.tiff"), cv2.IMREAD_UNCHANGED)
    network = endoscale.DepthNetwork(fuse_size=fuse)  # the shipped model
    values, kind = network.predict(sequence.frames[0])
    assert kind == "disparity" and values.dtype == np.float32
    assert values.shape == sequence.frames[0].shape[:2]
    np.testing.assert_array_equal(values, cli)
    depth, kind = network.predict(sequence.frames[0], kind="depth")
    assert kind == "depth"
    # Monodepth2's disp_to_depth (min 0.1, max 100) of the same disparity.
    np.testing.assert_allclose(depth, 1 / (1 / 100 + (1 / 0.1 - 1 / 100) * values), rtol=1e-5)
