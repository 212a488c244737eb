"""Bad arrays and arguments: TypeError / ValueError naming the argument, never a crash."""

import numpy as np
import pytest

import endoscale


@pytest.fixture(scope="module")
def camera():
    return endoscale.Camera(np.array([[300.0, 0, 160], [0, 300.0, 128], [0, 0, 1]]), (320, 256))


@pytest.fixture(scope="module")
def pipeline(camera):
    return endoscale.Pipeline(camera)


def image(h=256, w=320):
    return np.zeros((h, w, 3), np.uint8)


@pytest.mark.parametrize("bad, error, words", [
    (np.zeros((256, 320, 3), np.float32), TypeError, "image: dtype float32, expected uint8"),
    (np.zeros((256, 320), np.uint8), ValueError, "image: shape (256, 320), expected (H, W, 3)"),
    (np.zeros((256, 320, 4), np.uint8), ValueError, "image: shape (256, 320, 4)"),
    (np.zeros((0, 320, 3), np.uint8), ValueError, "image: is empty"),
    (np.zeros((256, 320, 3), np.uint8)[:, :, ::-1], ValueError, "np.ascontiguousarray(image)"),
    (np.zeros((256, 640, 3), np.uint8)[:, ::2], ValueError, "not contiguous"),
    (np.zeros((128, 160, 3), np.uint8), ValueError,
     "the camera is calibrated for 320x256, the frames are 160x128"),
])
def test_bad_images(pipeline, bad, error, words):
    with pytest.raises(error) as e:
        pipeline.process(bad)
    assert words in str(e.value)


def test_a_crop_is_taken_as_a_view(pipeline):
    big = np.zeros((300, 400, 3), np.uint8)
    result = pipeline.process(big[10:266, 20:340])  # rows strided: no copy needed, no error
    assert result.depth_mm.shape == (256, 320)


def test_bad_masks_and_maps(pipeline):
    frames_before = pipeline.frames_processed
    with pytest.raises(TypeError, match="mask: dtype int32"):
        pipeline.process(image(), mask=np.zeros((256, 320), np.int32))
    with pytest.raises(ValueError, match="mask: is 10x10"):
        pipeline.process(image(), mask=np.zeros((10, 10), np.uint8))
    with pytest.raises(TypeError, match=r"relative: dtype float64.*astype\(np.float32\)"):
        pipeline.process(image(), relative=np.ones((256, 320)))
    with pytest.raises(ValueError, match="relative: is 100x100"):
        pipeline.process(image(), relative=np.ones((100, 100), np.float32))
    with pytest.raises(ValueError, match="relative_kind"):
        pipeline.process(image(), relative=np.ones((256, 320), np.float32), relative_kind="x")
    assert pipeline.frames_processed == frames_before  # refused frames are not counted


def test_bad_options_name_the_argument(camera):
    with pytest.raises(ValueError, match="^radius_mm: "):
        endoscale.Pipeline(camera, radius_mm=0)
    with pytest.raises(ValueError, match="^scale_time_constant: "):
        endoscale.Pipeline(camera, scale_time_constant=-1)
    with pytest.raises(ValueError, match="scale_model"):
        endoscale.Pipeline(camera, scale_model="quadratic")
    with pytest.raises(ValueError, match="size"):
        endoscale.Pipeline(camera, size=(300, 200))
    with pytest.raises(ValueError, match="segmenter"):
        endoscale.Pipeline(camera, segmenter="sam")
    with pytest.raises(ValueError, match="preset"):
        endoscale.Pipeline(camera, preset="slow")
    with pytest.raises(TypeError, match="unknown option.*radius"):
        endoscale.Pipeline(camera, radius=4)
    with pytest.raises(TypeError, match="^radius_mm: expected a number, got str"):
        endoscale.Pipeline(camera, radius_mm="4.5")
    with pytest.raises(TypeError, match=r"^fuse_size: expected \(width, height\)"):
        endoscale.Pipeline(camera, fuse_size=(480,))
    with pytest.raises(TypeError, match="^field_stop: expected a bool"):
        endoscale.Pipeline(camera, field_stop="no")
    with pytest.raises(ValueError, match="nowhere"):
        endoscale.Pipeline(camera, weights="/nowhere/model")
    with pytest.raises(ValueError, match="max_depth"):
        endoscale.depth_metrics(np.ones((4, 4), np.float32), np.ones((4, 4), np.float32),
                                max_depth=0)
    with pytest.raises(ValueError, match="pred: shape"):
        endoscale.depth_metrics(np.ones((4, 4), np.float32), np.ones((5, 4), np.float32))
    with pytest.raises(ValueError, match="head"):
        endoscale.segment(image(), head="tools")
    with pytest.raises(ValueError):
        endoscale.DepthNetwork(size=(100, 100))


def test_outputs_own_their_memory(pipeline):
    result = pipeline.process(image())
    assert result.depth_mm.flags["C_CONTIGUOUS"] and result.depth_mm.flags["WRITEABLE"]
    result.depth_mm[0, 0] = 1  # writable, and nothing else shares it
    del pipeline
    assert result.relative.sum() >= 0


def test_arrays_of_any_dtype_and_shape_raise_and_never_crash(camera, pipeline):
    """Seeded: every call, fed arrays of random dtypes and shapes, raises TypeError or
    ValueError or returns; the interpreter survives."""
    rng = np.random.default_rng(19)
    dtypes = [np.uint8, np.int8, np.uint16, np.int32, np.float32, np.float64, np.bool_,
              np.complex64]
    shapes = [(), (0,), (5,), (256, 320), (256, 320, 1), (256, 320, 3), (256, 320, 4),
              (3, 256, 320), (1, 1), (256, 0, 3)]
    segmenter = endoscale.Segmenter("color")
    calls = [
        lambda a: pipeline.process(a),
        lambda a: pipeline.process(image(), mask=a),
        lambda a: pipeline.process(image(), relative=a),
        lambda a: endoscale.estimate_poses(a, camera),
        lambda a: endoscale.estimate_poses(np.zeros((256, 320), np.uint8), camera, image=a),
        lambda a: segmenter.segment(a),
        lambda a: endoscale.depth_metrics(a, a),
    ]
    outcomes = {"returned": 0, "refused": 0}
    for _ in range(150):
        dtype = dtypes[rng.integers(len(dtypes))]
        shape = shapes[rng.integers(len(shapes))]
        a = (rng.random(shape) * 255).astype(dtype)
        if rng.random() < 0.3 and a.ndim >= 2:
            a = a[::-1]  # a negative-stride view
        call = calls[rng.integers(len(calls))]
        try:
            call(a)
            outcomes["returned"] += 1
        except (TypeError, ValueError) as e:
            assert str(e), "an error without a message"
            outcomes["refused"] += 1
    assert outcomes["refused"] > 50 and outcomes["returned"] > 0, outcomes
