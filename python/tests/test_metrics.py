"""depth_metrics against the formulas in NumPy, and against `endoscale eval`'s definitions."""

import numpy as np
import pytest

import endoscale


def numpy_metrics(pred, gt, max_depth, median_scaling):
    valid = (gt > 0) & (gt <= max_depth) & (pred > 0)
    p, g = pred[valid].astype(np.float64), gt[valid].astype(np.float64)
    ratio = np.median(g) / np.median(p) if median_scaling else 1.0
    p = p * ratio
    worst = np.maximum(p / g, g / p)
    return {
        "abs_rel": np.mean(np.abs(p - g) / g),
        "sq_rel": np.mean((p - g) ** 2 / g),
        "rmse": np.sqrt(np.mean((p - g) ** 2)),
        "rmse_log": np.sqrt(np.mean((np.log(p) - np.log(g)) ** 2)),
        "mae": np.mean(np.abs(p - g)),
        "a1": np.mean(worst < 1.25),
        "a2": np.mean(worst < 1.25 ** 2),
        "a3": np.mean(worst < 1.25 ** 3),
        "ratio": ratio,
        "counted": int(valid.sum()),
    }


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_the_metrics_are_the_formulas(dtype):
    rng = np.random.default_rng(7)
    gt = rng.uniform(20, 200, (64, 80)).astype(dtype)  # some beyond max_depth
    # A proportional prediction with smooth and pixel errors, as a network's, some unknown.
    yy, xx = np.mgrid[0:64, 0:80]
    pred = (0.8 * gt * (1 + 0.1 * np.sin(xx / 9.0)) * rng.lognormal(0, 0.05, gt.shape)).astype(dtype)
    pred[:5] = 0
    m = endoscale.depth_metrics(pred, gt, max_depth=150.0)
    for key, scaled in (("metric", False), ("median_scaled", True)):
        expected = numpy_metrics(pred, gt, 150.0, scaled)
        for name, value in expected.items():
            assert m[key][name] == pytest.approx(value, rel=1e-5), (key, name)
        assert m[key]["unknown"] == int(((gt > 0) & (gt <= 150) & (pred <= 0)).sum())
    assert m["median_scaled"]["abs_rel"] < m["metric"]["abs_rel"]


def test_no_pixel_to_count_is_a_result_with_a_reason():
    m = endoscale.depth_metrics(np.zeros((4, 4), np.float32), np.ones((4, 4), np.float32))
    assert m["metric"] is None and m["median_scaled"] is None
    assert m["reason"]
