"""endoscale.Camera against the calibration files as OpenCV's own reader sees them."""

import cv2
import numpy as np
import pytest

import endoscale
from conftest import SOURCE_DIR

TESTDATA = SOURCE_DIR / "src/endoscale/core/testdata"


def opencv_matrix(path, key):
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    return fs.getNode(key).mat()


@pytest.mark.parametrize("name", ["opencv_camera.yaml", "opencv_camera.json"])
def test_opencv_files_read_as_opencv_reads_them(name):
    path = TESTDATA / name
    camera = endoscale.Camera.load(str(path))
    np.testing.assert_array_equal(camera.K, opencv_matrix(path, "camera_matrix"))
    np.testing.assert_array_equal(camera.dist,
                                  opencv_matrix(path, "distortion_coefficients").ravel())
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    assert camera.size == (int(fs.getNode("image_width").real()),
                           int(fs.getNode("image_height").real()))
    assert camera.K.dtype == np.float64 and camera.K.shape == (3, 3)
    assert camera.path == str(path)


def test_ros_camera_info_and_scared_files():
    ros = endoscale.Camera.load(str(TESTDATA / "ros_camera_info.yaml"))
    assert ros.model == "plumb_bob" and ros.dist.shape == (5,)
    fisheye = endoscale.Camera.load(str(TESTDATA / "ros_fisheye.yaml"))
    assert fisheye.model == "fisheye" and fisheye.dist.shape == (4,)
    scared = endoscale.Camera.load(str(TESTDATA / "scared_stereo_calib.json"))
    assert scared.width > 0 and scared.K[0, 0] > 0


def test_resized_keeps_pixel_centres():
    camera = endoscale.Camera.load(str(TESTDATA / "opencv_camera.yaml"))
    w, h = camera.size
    half = camera.resized(w // 2, h // 2)
    s = (w // 2) / w
    assert half.size == (w // 2, h // 2)
    assert half.K[0, 0] == pytest.approx(camera.K[0, 0] * s)
    assert half.K[0, 2] == pytest.approx(s * (camera.K[0, 2] + 0.5) - 0.5)
    np.testing.assert_array_equal(half.dist, camera.dist)
    assert half.path == ""  # the file describes the other size


def test_camera_from_numbers_and_its_rays():
    K = np.array([[300.0, 0, 159.5], [0, 300.0, 127.5], [0, 0, 1]])
    camera = endoscale.Camera(K, (320, 256))
    assert camera.model == "none"
    rays = camera.rays()
    assert rays.shape == (256, 320, 3) and rays.dtype == np.float32
    # Without distortion a pixel's ray is K^-1 [u v 1].
    v, u = 10, 300
    np.testing.assert_allclose(rays[v, u], np.linalg.solve(K, [u, v, 1.0]), rtol=1e-6)
    assert camera.rays(4).shape == (64, 80, 3)
    distorted = endoscale.Camera(K, (320, 256), dist=[-0.3, 0.1, 0, 0])
    assert distorted.model == "plumb_bob"
    # A corner's undistorted ray lies further out than its pinhole one (barrel distortion).
    assert abs(distorted.rays()[0, 0, 0]) > abs(rays[0, 0, 0])


def test_bad_calibrations_are_value_errors_naming_the_file():
    with pytest.raises(ValueError, match="bad_negative_fx.yaml"):
        endoscale.Camera.load(str(TESTDATA / "bad_negative_fx.yaml"))
    with pytest.raises(ValueError, match="missing.yaml"):
        endoscale.Camera.load("missing.yaml")
    with pytest.raises(ValueError, match="K"):
        endoscale.Camera(np.eye(2), (320, 256))
    with pytest.raises(ValueError, match="fx"):
        endoscale.Camera(np.diag([-1.0, 1.0, 1.0]), (320, 256))
    with pytest.raises(ValueError, match="model"):
        endoscale.Camera(np.eye(3), (320, 256), model="pinhole")
