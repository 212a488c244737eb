# Type stubs of endoscale's compiled module (python/module.cc). The package's own calls
# (estimate_poses, Pipeline, ...) are typed in endoscale/__init__.py.
from typing import Any, Dict, Optional, Tuple

import numpy as np
import numpy.typing as npt

__version__: str

class Camera:
    """A calibrated monocular camera (x right, y down, z forward; pixels with (0, 0) at the
    centre of the top-left pixel)."""
    def __init__(self, K: npt.ArrayLike, size: Tuple[int, int],
                 dist: Optional[npt.ArrayLike] = ..., model: Optional[str] = ...) -> None: ...
    @staticmethod
    def load(path: str, size: Optional[Tuple[int, int]] = ...) -> Camera:
        """Reads OpenCV YAML/JSON, ROS camera_info and SCARED calibrations; `size` is the
        fallback image size for files that give none (SCARED's)."""
    @property
    def K(self) -> npt.NDArray[np.float64]: ...
    @property
    def dist(self) -> npt.NDArray[np.float64]: ...
    @property
    def model(self) -> str: ...
    @property
    def size(self) -> Tuple[int, int]: ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def path(self) -> str: ...
    def resized(self, width: int, height: int) -> Camera: ...
    def rays(self, stride: int = ...) -> npt.NDArray[np.float32]:
        """(ceil(H/stride), ceil(W/stride), 3): each sampled pixel's undistorted ray (x, y, 1);
        depth_mm[::stride, ::stride, None] * rays are the points in mm."""

class Segmenter:
    def __init__(self, name: str = ..., weights: Optional[str] = ..., head: str = ...,
                 threads: int = ..., device: str = ...) -> None: ...
    def segment(self, image: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]: ...

class DepthNetwork:
    def __init__(self, weights: Optional[str] = ..., size: Optional[Tuple[int, int]] = ...,
                 fuse_size: Optional[Tuple[int, int]] = ..., precision: Optional[str] = ...,
                 threads: Optional[int] = ..., device: str = ..., normalize: str = ...,
                 model_output: str = ...) -> None: ...
    def predict(self, image: npt.NDArray[np.uint8],
                kind: str = ...) -> Tuple[npt.NDArray[np.float32], str]: ...
    @property
    def size(self) -> Tuple[int, int]: ...
    @property
    def weights(self) -> str: ...

class _Pipeline:
    def __init__(self, camera: Camera, options: Dict[str, Any]) -> None: ...
    def process(self, image: npt.NDArray[np.uint8], mask: Optional[np.ndarray] = ...,
                relative: Optional[np.ndarray] = ..., relative_kind: str = ...,
                frame: Optional[str] = ...) -> Tuple[np.ndarray, Optional[np.ndarray], str, str]: ...
    def reset(self) -> None: ...
    @property
    def frames_processed(self) -> int: ...
    @property
    def field_stop(self) -> str: ...

def _estimate_poses(mask: np.ndarray, camera: Camera, radius_mm: float = ...,
                    image: Optional[np.ndarray] = ...) -> str: ...

def depth_metrics(pred: np.ndarray, gt: np.ndarray,
                  max_depth: float = ...) -> Dict[str, Optional[Dict[str, float]]]:
    """Eigen et al.'s metrics over 0 < gt <= max_depth (mm) and pred > 0, as `endoscale eval`:
    {"metric": {...}, "median_scaled": {...}}, each with abs_rel, sq_rel, rmse, rmse_log, mae,
    a1, a2, a3, ratio, counted, unknown; None (and a "reason") when no pixel counts."""
