"""endoscale.Pipeline against `endoscale run` over the same frames: the same depth maps, bit for
bit, and the same records, timings aside; the scale filter over calls; two pipelines in two
threads."""

import json
import threading

import cv2
import numpy as np
import pytest

import endoscale
from conftest import run_cli


def run_records(folder, stems):
    return [json.loads((folder / f"{s}.json").read_text()) for s in stems]


def comparable(record, drop_settings=False):
    record = dict(record)
    record.pop("timings_ms")
    if drop_settings:
        record.pop("settings")
    else:
        record["settings"] = dict(record["settings"], input="")
    return record


@pytest.fixture(scope="module")
def run_default(binary, sequence, tmp_path_factory):
    """`endoscale run` on the frames: the colour segmenter and the shipped network."""
    out = tmp_path_factory.mktemp("run") / "out"
    run_cli(binary, "run", "--input", sequence.frames_dir, "--camera", sequence.camera_path,
            "--output", out, "--quiet")
    return out


def test_the_same_frames_give_runs_depth_and_records(sequence, run_default):
    camera = endoscale.Camera.load(str(sequence.camera_path))
    pipeline = endoscale.Pipeline(camera)
    records = run_records(run_default, sequence.stems)
    sources = []
    for stem, image, record in zip(sequence.stems, sequence.frames, records):
        result = pipeline.process(image, frame=stem)
        depth = cv2.imread(str(run_default / f"{stem}.depth.tiff"), cv2.IMREAD_UNCHANGED)
        if depth is None:  # no scale: run wrote the relative map
            assert result.scale["source"] == "none"
            assert not result.depth_mm.any()
        else:
            assert result.depth_mm.dtype == np.float32
            assert result.depth_mm.tobytes() == depth.tobytes()
        assert comparable(result.record()) == comparable(record)
        assert result.relative_kind == "disparity" and result.relative.shape == image.shape[:2]
        sources.append(result.scale["source"])
    assert pipeline.frames_processed == len(sequence.stems)
    assert "this_frame" in sources
    # A scale comes with its uncertainty, as the record has it.
    last = records[-1]["scale"]
    assert result.scale["uncertainty"] == last.get("log_std")


def test_given_masks_and_maps_give_runs_depth(binary, sequence, tmp_path):
    """run --mask: the masks handed in instead; and maps handed in give the same depth."""
    out = tmp_path / "out"
    run_cli(binary, "run", "--input", sequence.frames_dir, "--camera", sequence.camera_path,
            "--mask", sequence.folder, "--output", out, "--quiet")
    camera = endoscale.Camera.load(str(sequence.camera_path))
    with_masks = endoscale.Pipeline(camera)
    with_maps = endoscale.Pipeline(camera)
    for stem, image, mask, record in zip(sequence.stems, sequence.frames, sequence.masks,
                                         run_records(out, sequence.stems)):
        result = with_masks.process(image, mask=mask, frame=stem)
        depth = cv2.imread(str(out / f"{stem}.depth.tiff"), cv2.IMREAD_UNCHANGED)
        assert result.depth_mm.tobytes() == depth.tobytes()
        assert comparable(result.record(), drop_settings=True) == comparable(
            record, drop_settings=True)
        # The network's own map handed back in: the same frame again.
        again = with_maps.process(image, mask=mask, relative=result.relative, frame=stem)
        assert again.depth_mm.tobytes() == result.depth_mm.tobytes()
        assert again.relative is result.relative  # the caller's array, not a copy


def test_the_scale_is_carried_over_a_frame_without_a_tool_and_reset_forgets(sequence):
    camera = endoscale.Camera.load(str(sequence.camera_path))
    pipeline = endoscale.Pipeline(camera)
    first = pipeline.process(sequence.frames[0], mask=sequence.masks[0])
    assert first.scale["source"] == "this_frame", first.reason
    assert first.depth_mm.max() > 0
    no_tool = np.zeros_like(sequence.masks[1])
    carried = pipeline.process(sequence.frames[1], mask=no_tool)
    assert carried.status == "no_tool"
    assert carried.scale["source"] == "carried"
    assert carried.scale["eta"] == pytest.approx(first.scale["eta"])
    assert carried.scale["uncertainty"] > first.scale["uncertainty"]
    assert carried.depth_mm.max() > 0
    pipeline.reset()
    assert pipeline.frames_processed == 0
    fresh = pipeline.process(sequence.frames[1], mask=no_tool)
    assert fresh.scale["source"] == "none" and fresh.scale["eta"] is None
    assert not fresh.depth_mm.any()
    assert fresh.record()["frame"] == "frame_000000"


def test_metric_depth_is_near_the_truth(sequence):
    camera = endoscale.Camera.load(str(sequence.camera_path))
    pipeline = endoscale.Pipeline(camera)
    result = pipeline.process(sequence.frames[0], mask=sequence.masks[0])
    m = endoscale.depth_metrics(result.depth_mm, sequence.depths[0])
    assert m["metric"]["abs_rel"] < 0.5  # the shipped network on a rendered frame
    assert m["median_scaled"]["abs_rel"] <= m["metric"]["abs_rel"] + 1e-9 or \
        m["median_scaled"]["abs_rel"] < 0.3


def test_two_pipelines_in_two_threads_do_not_disturb_each_other(sequence):
    camera = endoscale.Camera.load(str(sequence.camera_path))
    # Alone first: what each should give.
    expected = {}
    for name, frames in (("forward", sequence.frames), ("backward", sequence.frames[::-1])):
        p = endoscale.Pipeline(camera)
        expected[name] = [p.process(f).depth_mm for f in frames]
    results, errors = {}, []

    def work(name, frames):
        try:
            p = endoscale.Pipeline(camera)
            results[name] = [p.process(f).depth_mm for f in frames * 2][len(frames):]
            p.reset()
            results[name] = [p.process(f).depth_mm for f in frames]
        except Exception as e:  # surfaced below
            errors.append(e)

    threads = [threading.Thread(target=work, args=("forward", sequence.frames)),
               threading.Thread(target=work, args=("backward", sequence.frames[::-1]))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    for name in expected:
        for a, b in zip(results[name], expected[name]):
            assert a.tobytes() == b.tobytes()


def test_the_gil_is_released_while_a_frame_is_computed(sequence):
    """A Python thread keeps running while another is inside process()."""
    camera = endoscale.Camera.load(str(sequence.camera_path))
    pipeline = endoscale.Pipeline(camera)
    ticks = []
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks.append(1)

    counter = threading.Thread(target=count)
    counter.start()
    try:
        for image in sequence.frames:
            before = len(ticks)
            pipeline.process(image)
            assert len(ticks) > before
    finally:
        done.set()
        counter.join()
