"""endoscale: metric depth for monocular endoscopes, from the instruments' shafts.

The library's calls with NumPy arrays in and out (images BGR uint8, as OpenCV gives them).
Conventions, as in the records `endoscale run` writes (docs/FORMATS.md): the camera frame is
x right, y down, z forward; lengths are mm (ROS expects metres: divide by 1000); `tip_px` is a
distorted pixel, `edges_px` are lines in undistorted (ideal) pixels; mask labels are 0 tissue,
1 shaft, 2 wrist, 3 claspers, or a binary mask (0 / non-zero).

Every call that computes releases the GIL. Bad arrays and bad arguments raise TypeError or
ValueError naming the argument; expected failures (no tool in view, no scale) are results with
a status and a reason.
"""

from __future__ import annotations

import copy
import json
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from ._endoscale import Camera, DepthNetwork, Segmenter, __version__, depth_metrics
from . import _endoscale

__all__ = [
    "Camera",
    "DepthNetwork",
    "FrameResult",
    "Instrument",
    "Pipeline",
    "Poses",
    "Segmenter",
    "__version__",
    "depth_metrics",
    "estimate_poses",
    "segment",
]


def _vector(value: Optional[list]) -> Optional[np.ndarray]:
    return None if value is None else np.asarray(value, dtype=np.float64)


class Instrument:
    """One instrument of a frame, as its record holds it (camera frame, mm).

    status / reason: "ok", or why not ("degenerate": not solvable reliably; "inconsistent":
    solved, but the depth network contradicts it; use "ok" poses only). The pose fields are None
    when the axis was not solved; `tip_mm` and `tip_px` are None when the tip is out of view.
    axis_direction: unit, from the tip back along the shaft. axis_point_mm: the axis point
    closest to the camera centre. edges_px: (2, 3), the silhouette edges as ideal-pixel lines
    a u + b v + c = 0 (a^2 + b^2 = 1). quality: the record's "quality" dict (the axis
    direction's and tip's 1-sigma uncertainty, the edges' residuals, ...).
    """

    __slots__ = ("_entry", "id", "status", "reason", "axis_direction", "axis_point_mm",
                 "radius_mm", "tip_mm", "tip_px", "tip_source", "edges_px", "quality")

    def __init__(self, entry: Dict[str, Any]):
        self._entry = entry
        self.id: int = entry["id"]
        self.status: str = entry["status"]
        self.reason: str = entry.get("reason", "")
        self.axis_direction = _vector(entry.get("axis_direction"))
        self.axis_point_mm = _vector(entry.get("axis_point_mm"))
        self.radius_mm: Optional[float] = entry.get("radius_mm")
        self.tip_mm = _vector(entry.get("tip_mm"))
        self.tip_px = _vector(entry.get("tip_px"))
        self.tip_source: Optional[str] = entry.get("tip_source")
        edges = entry.get("edges_px")
        self.edges_px = None if edges is None else np.asarray(edges, dtype=np.float64)
        self.quality: Optional[Dict[str, Any]] = entry.get("quality")

    def record(self) -> Dict[str, Any]:
        """This instrument's entry of the JSON record (a copy)."""
        return copy.deepcopy(self._entry)

    def __repr__(self) -> str:
        tip = "unseen" if self.tip_mm is None else np.array2string(self.tip_mm, precision=2)
        return f"Instrument(id={self.id}, status={self.status!r}, tip_mm={tip})"


class Poses(list):
    """The instruments of one frame (a list of Instrument), with the frame's status and reason:
    "ok" when any instrument is solved, "no_tool", "degenerate", or "inconsistent" (every solved
    instrument refused because the depth network contradicts it)."""

    def __init__(self, record: Dict[str, Any]):
        super().__init__(Instrument(e) for e in record["instruments"])
        self._record = record
        self.status: str = record["status"]
        self.reason: str = record["reason"]

    def record(self) -> Dict[str, Any]:
        """The frame's JSON record, as `endoscale pose --json` writes it (a copy)."""
        return copy.deepcopy(self._record)


def estimate_poses(mask: np.ndarray, camera: Camera, radius_mm: float = 4.5,
                   image: Optional[np.ndarray] = None) -> Poses:
    """The 3D pose of each instrument shaft in `mask`, as `endoscale pose` solves it.

    mask: (H, W) uint8, labels or binary (a bool array is taken as binary), at the
    calibration's size. image: optional (H, W, 3) BGR or (H, W) grey uint8: each edge is then
    refined on the image's gradient. radius_mm: the shaft's radius.
    Raises ValueError for sizes that differ from the calibration's.
    """
    return Poses(json.loads(_endoscale._estimate_poses(mask, camera, radius_mm, image)))


def segment(image: np.ndarray, segmenter: str = "color", weights: Optional[str] = None,
            head: Optional[str] = None) -> np.ndarray:
    """The instrument labels of a BGR image ((H, W, 3) uint8), (H, W) uint8, as
    `endoscale segment` writes them: head "parts" (default) 0 tissue, 1 shaft, 2 wrist,
    3 claspers; "binary" 0 / 255; "instruments" 0 and the 7 instrument types (give
    estimate_poses `labels > 0`: types are not parts).

    segmenter: "color" (no weights), "lite" (the shipped small U-Net by default), or a
    checkpoint of "unet11", "unet16", "albunet", "linknet34" in `weights`. The network is
    loaded on every call: for a video, make a Segmenter once and call its .segment().
    """
    return Segmenter(segmenter, weights, head or "parts").segment(image)


class FrameResult:
    """One frame through the Pipeline.

    depth_mm: (H, W) float32, metric depth in mm, 0 where unknown (outside the field stop, or
    everywhere when the frame has no scale). relative: the relative map the scale was fitted on
    (the network's, a disparity; the caller's own map when one was given), relative_kind its
    kind. status / reason: the record's ("ok", "no_tool", "no_scale", ...). scale: eta, gamma,
    model, space, source ("this_frame", "carried", "none") and uncertainty (the standard
    deviation of log(eta)); eta and gamma are None without a scale. instruments: the poses.
    """

    __slots__ = ("depth_mm", "relative", "relative_kind", "status", "reason", "scale",
                 "instruments", "_record")

    def __init__(self, depth_mm: np.ndarray, relative: np.ndarray, relative_kind: str,
                 record: Dict[str, Any]):
        self.depth_mm = depth_mm
        self.relative = relative
        self.relative_kind = relative_kind
        self._record = record
        self.status: str = record["status"]
        self.reason: str = record["reason"]
        s = record["scale"]
        self.scale: Dict[str, Any] = {
            "source": s["source"],
            "eta": s.get("eta"),
            "gamma": s.get("gamma"),
            "model": s.get("model"),
            "space": s.get("space"),
            "uncertainty": s.get("log_std"),
            "samples": s["samples"],
            "instruments": s["instruments"],
        }
        self.instruments: List[Instrument] = [Instrument(e) for e in record["instruments"]]

    def record(self) -> Dict[str, Any]:
        """The frame's JSON record, as `endoscale run` writes it (a copy; its settings have an
        empty "input": the frames came from the caller)."""
        return copy.deepcopy(self._record)

    def __repr__(self) -> str:
        return (f"FrameResult(frame={self._record['frame']!r}, status={self.status!r}, "
                f"scale={self.scale['source']!r})")


class Pipeline:
    """`endoscale run`'s per-frame work, one frame at a time: segmentation, the depth network,
    the instruments' poses, the scale fit and its temporal filter, metric depth.

    The scale filter is kept between calls, so that a video processed frame by frame gets the
    same "carried" scales as `endoscale run` over it; .reset() starts a new sequence (and finds
    the lens's field stop again on its first frame). For unrelated images, give
    scale_time_constant=0 (each frame its own scale). Keyword arguments have `run`'s names and
    defaults: radius_mm 4.5 (mm); weights (the depth network: None, the shipped model);
    segmenter "color" | "lite" | "unet11" | ..., seg_weights, head "parts"; scale_model "scale" |
    "affine"; preset "fast" | "paper" (the paper's two passes, 320x256 fused with 480x384);
    size and fuse_size (width, height), multiples of 32; scale_time_constant 5 (frames);
    max_shaft_disagreement 0.15 (log; 0: poses are not checked against the depth network);
    map_log_std 0.1 (log: the depth network's own scale error, added to the scale's log_std);
    precision "auto" | "fp32" | "bf16" | "int8"; threads (None: all cores); device "cpu" | "cuda";
    max_depth_mm 300; field_stop True; refine_edges False (given masks' edges on the image).

    One Pipeline is not for two threads at once; two Pipelines in two threads are independent.
    """

    def __init__(self, camera: Camera, **options: Any):
        known = {"radius_mm", "weights", "segmenter", "seg_weights", "head", "scale_model",
                 "preset", "size", "fuse_size", "normalize", "threads", "device", "precision",
                 "scale_time_constant", "max_shaft_disagreement", "map_log_std", "max_depth_mm",
                 "field_stop", "refine_edges"}
        unknown = sorted(set(options) - known)
        if unknown:
            raise TypeError(f"Pipeline: unknown option(s) {', '.join(unknown)}; "
                            f"known: {', '.join(sorted(known))}")
        self.camera = camera
        self._pipeline = _endoscale._Pipeline(camera, options)

    def process(self, image: np.ndarray, mask: Optional[np.ndarray] = None,
                relative: Optional[np.ndarray] = None, relative_kind: str = "disparity",
                frame: Optional[str] = None) -> FrameResult:
        """The next frame: `image` (H, W, 3) BGR uint8 at the calibration's size.

        mask: a given instrument mask ((H, W) uint8 labels or binary, or bool) instead of the
        segmenter's. relative: a given relative map ((H, W) float32, `relative_kind`
        "disparity" or "depth") instead of the network's. frame: the name in the record
        (default "frame_000000", "frame_000001", ... as a video's). Raises ValueError for a
        frame, mask or map of the wrong size; the filter is then unchanged.
        """
        depth, rel, kind, text = self._pipeline.process(image, mask, relative, relative_kind,
                                                        frame)
        return FrameResult(depth, relative if rel is None else rel, kind, json.loads(text))

    def reset(self) -> None:
        """Starts a new sequence: the scale filter forgets, the field stop is found again."""
        self._pipeline.reset()

    @property
    def frames_processed(self) -> int:
        """Frames processed since construction or the last reset."""
        return self._pipeline.frames_processed

    @property
    def field_stop(self) -> str:
        """What the field-stop detection found on the sequence's first frame."""
        return self._pipeline.field_stop
