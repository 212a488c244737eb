#!/usr/bin/env python3
"""Writes the fuzz targets' seed corpora (fuzz/corpus/<target>/) from the project's test data
and from small files made here (synthetic only), and prints what it wrote. Re-run after a
format changes:  /usr/bin/python3 fuzz/make_corpus.py"""
import io
import json
import pathlib
import shutil
import struct
import zipfile

import cv2
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
CORPUS = ROOT / "fuzz" / "corpus"


def target(name):
    d = CORPUS / name
    shutil.rmtree(d, ignore_errors=True)
    d.mkdir(parents=True)
    return d


def npy_bytes(array, version=1):
    buf = io.BytesIO()
    np.lib.format.write_array(buf, array, version=(version, 0))
    return buf.getvalue()


def encoded(ext, image):
    ok, data = cv2.imencode(ext, image)
    assert ok
    return data.tobytes()


def main():
    # The calibration loader: the test data's files (good and bad), less the third-party one.
    d = target("calibration")
    for p in sorted((ROOT / "src/endoscale/core/testdata").iterdir()):
        if p.suffix in (".yaml", ".json"):
            shutil.copy(p, d / p.name)
    stereo = {"K1": {"rows": 3, "cols": 3, "dt": "d", "data": [520.0, 0, 310, 0, 521.0, 250, 0, 0, 1]},
              "D1": {"rows": 1, "cols": 5, "dt": "d", "data": [-0.1, 0.02, 0, 0, 0]},
              "image_size": [640, 512]}
    (d / "stereo_calib.json").write_text(json.dumps(stereo))
    fs = cv2.FileStorage(str(d / "endoscope_calibration.yaml"), cv2.FILE_STORAGE_WRITE)
    fs.write("M1", np.array([[520.0, 0, 310], [0, 521, 250], [0, 0, 1]]))
    fs.write("D1", np.array([[-0.1, 0.02, 0, 0, 0]]))
    fs.release()

    # The relative-map readers: .npy (float32 / float64, 2-D and (1, H, W), versions 1 and 2),
    # a float TIFF, a 16-bit PNG.
    d = target("relative_map")
    rng = np.random.default_rng(5)
    m = rng.uniform(0.1, 1, (6, 8)).astype(np.float32)
    (d / "f4.npy").write_bytes(npy_bytes(m))
    (d / "f8_v2.npy").write_bytes(npy_bytes(m.astype(np.float64), version=2))
    (d / "f4_3d.npy").write_bytes(npy_bytes(m[None]))
    (d / "map.tiff").write_bytes(encoded(".tiff", m))
    (d / "map16.png").write_bytes(encoded(".png", (m * 60000).astype(np.uint16)))

    # The mask: label PNGs (a shaft band ending in a wrist and claspers) and binary ones; and a
    # raw mask (two size bytes, then pixels).
    d = target("mask")
    labels = np.zeros((48, 64), np.uint8)
    for v in range(48):
        u0 = int(10 + 0.5 * v)
        labels[v, u0:u0 + 10] = 1 if v > 20 else (2 if v > 12 else 3)
    (d / "labels.png").write_bytes(encoded(".png", labels))
    (d / "binary.png").write_bytes(encoded(".png", np.where(labels > 0, 255, 0).astype(np.uint8)))
    (d / "raw_labels.bin").write_bytes(bytes([64 - 8, 48 - 8]) + labels.tobytes())

    # Checkpoints: the test data's torch.save files (zip and legacy; the hostile ones too).
    d = target("checkpoint")
    for p in sorted((ROOT / "src/endoscale/checkpoint/testdata").glob("*.pth")):
        shutil.copy(p, d / p.name)

    # The unpickler: the pickle programs inside those checkpoints.
    d = target("unpickle")
    for p in sorted((ROOT / "src/endoscale/checkpoint/testdata").glob("*_zip.pth")):
        with zipfile.ZipFile(p) as z:
            name = next(n for n in z.namelist() if n.endswith("data.pkl"))
            (d / (p.stem + ".pkl")).write_bytes(z.read(name))
    import pickle
    (d / "plain.pkl").write_bytes(pickle.dumps({"a": [1, 2.5, "x", (True, None)]}, protocol=2))

    # Frame records: made by the project's own tools in its tests (tests write them); here a
    # minimal valid one of each kind.
    d = target("frame_record")
    pose = {"frame": "000000", "status": "ok", "reason": "",
            "instruments": [{"id": 0, "status": "ok", "reason": "",
                             "axis_direction": [0.1, 0.2, 0.97], "axis_point_mm": [1, 2, 60],
                             "radius_mm": 4.5, "tip_mm": [0, 1, 55], "tip_px": [300, 250],
                             "tip_source": "rim", "edges_px": [[1, 0, -10], [-1, 0, 40]],
                             "quality": {"angular_width_deg": 8, "direction_std_deg": 0.3,
                                         "tip_std_mm": [0.1, 0.1, 0.5], "edge_rms_px": [0.3, 0.4],
                                         "edge_inliers": [100, 90], "refined_on_image": False,
                                         "edges_from": ["mask", "mask"], "silhouette_fill": 0.97}},
                            {"id": 1, "status": "degenerate", "reason": "one edge"}],
            "timings_ms": {"pose": 3.2}}
    (d / "pose.json").write_text(json.dumps(pose, indent=2))
    run = dict(pose, scale={"source": "this_frame", "eta": 0.7, "gamma": 0.0, "space": "inverse_depth",
                            "model": "scale", "log_std": 0.02, "samples": 300, "instruments": 1,
                            "frame_fit": {"eta": 0.7, "gamma": 0, "model": "scale", "log_std": 0.02,
                                          "samples": 300, "instruments": 1, "groups": 4,
                                          "residual": 0.01, "inliers": 290,
                                          "relative_spread": 0.2, "innovation_sigmas": 0.5},
                            "residual": 0.01, "outlier_rejected": False},
               depth_unit="mm", depth_mm={"known_fraction": 0.9, "median": 70, "p10": 50, "p90": 90},
               filter_state={"initialised": True, "log_eta": -0.35, "variance": 0.001, "gamma": 0,
                             "space": "inverse_depth", "model": "scale",
                             "consecutive_outliers": 0, "carried_frames": 0},
               settings={"version": "0.1.0", "radius_mm": 4.5})
    (d / "run.json").write_text(json.dumps(run, indent=2))
    truth = {"instruments": [{"id": 0, "tip_mm": [0, 1, 55], "axis_direction": [0, 0, 1],
                              "radius_mm": 4.5, "roll_rad": 0.1, "jaw_opening_rad": 0.3}],
             "world_from_cam": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]}
    (d / "truth.json").write_text(json.dumps(truth))

    # The datasets' text files: Hamlyn's intrinsics (3x3 and 3x4) and SCARED's calibration.
    d = target("dataset_text")
    (d / "intrinsics_3x3.txt").write_text("12.0 0 7.5\n0 12.0 5.5\n0 0 1\n")
    (d / "intrinsics_3x4.txt").write_text("12.0,0,7.5,0\n0,12.0,5.5,0\n0,0,1,0\n")
    shutil.copy(CORPUS / "calibration" / "endoscope_calibration.yaml",
                d / "endoscope_calibration.yaml")

    for t in sorted(CORPUS.iterdir()):
        files = list(t.iterdir())
        print(f"{t.name}: {len(files)} seeds, {sum(f.stat().st_size for f in files)} bytes")


if __name__ == "__main__":
    main()
