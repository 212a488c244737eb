#!/usr/bin/env python3
"""What the held-out photometric error of `train depth` can reach on a rendered dataset.

For each validation target t of a dataset in endoscale synth's layout (the "val" split, every
frame with both neighbours), the error `train depth` logs as val_photometric (per pixel the
smaller photometric error of the two neighbours warped into t, no auto-masking; pe = 0.85
(1 - SSIM) / 2 + 0.15 L1 with 3x3 SSIM, train/losses.h), computed here with the renderer's TRUE
depth and camera poses (NNNNNN.depth.tiff, NNNNNN.json world_from_cam), with the neighbours
not warped, and with the neighbours only shifted by half a pixel (no geometry at all: bilinear
resampling averages the source's noise, which lowers the error by itself). Where the shift beats
the truth, the loss rewards blur over geometry on that data: sensor noise, not motion, dominates
its photometric error (docs/results.md: so on endoscale synth's default noise, not with
--no-noise).

    bench/photometric_floor.py DATASET [--split val]

Needs python3-torch and python3-opencv. Frames at their own size, with the sequence's pinhole K
(lens distortion is not undone: render with --distortion none).
"""
import argparse
import json
import pathlib

import cv2
import numpy as np
import torch
import torch.nn.functional as F


def camera_matrix(sequence):
    fs = cv2.FileStorage(str(sequence / "camera.yaml"), cv2.FILE_STORAGE_READ)
    return fs.getNode("camera_matrix").mat().astype(np.float64)


def frame(sequence, index):
    stem = f"{index:06d}"
    bgr = cv2.imread(str(sequence / f"{stem}.png"))
    rgb = torch.tensor(bgr[:, :, ::-1].astype(np.float32) / 255).permute(2, 0, 1)[None]
    depth = cv2.imread(str(sequence / f"{stem}.depth.tiff"), cv2.IMREAD_UNCHANGED)
    world_from_cam = np.array(json.loads((sequence / f"{stem}.json").read_text())["world_from_cam"],
                              np.float64).reshape(4, 4)
    return rgb, torch.tensor(depth)[None, None], world_from_cam


def ssim_dissimilarity(x, y):
    pad = lambda a: F.pad(a, (1, 1, 1, 1), mode="reflect")
    mu_x, mu_y = F.avg_pool2d(pad(x), 3, 1), F.avg_pool2d(pad(y), 3, 1)
    s_x = F.avg_pool2d(pad(x * x), 3, 1) - mu_x**2
    s_y = F.avg_pool2d(pad(y * y), 3, 1) - mu_y**2
    s_xy = F.avg_pool2d(pad(x * y), 3, 1) - mu_x * mu_y
    c1, c2 = 0.01**2, 0.03**2
    ssim = (2 * mu_x * mu_y + c1) * (2 * s_xy + c2) / ((mu_x**2 + mu_y**2 + c1) * (s_x + s_y + c2))
    return torch.clamp((1 - ssim) / 2, 0, 1)


def photometric_error(a, b):
    return 0.85 * ssim_dissimilarity(a, b).mean(1, True) + 0.15 * (a - b).abs().mean(1, True)


def warp(source, depth, K, cam_source_from_cam_target):
    """train/losses.h WarpToTarget: bilinear, align_corners, border padding."""
    h, w = depth.shape[-2:]
    v, u = torch.meshgrid(torch.arange(h, dtype=torch.float64), torch.arange(w, dtype=torch.float64),
                          indexing="ij")
    pixels = torch.stack([u, v, torch.ones_like(u)]).reshape(3, -1)
    K = torch.tensor(K)
    points = torch.linalg.inv(K) @ pixels * depth.reshape(1, -1).double()
    T = torch.tensor(cam_source_from_cam_target)
    q = K @ (T[:3, :3] @ points + T[:3, 3:])
    u_s, v_s = q[0] / (q[2] + 1e-7), q[1] / (q[2] + 1e-7)
    grid = torch.stack([u_s / (w - 1) * 2 - 1, v_s / (h - 1) * 2 - 1], -1).reshape(1, h, w, 2)
    return F.grid_sample(source, grid.float(), padding_mode="border", align_corners=True)


def shifted(source, offset_px):
    """The source resampled half a pixel off (bilinear, as the warp samples), no geometry."""
    h, w = source.shape[-2:]
    v, u = torch.meshgrid(torch.arange(h, dtype=torch.float32), torch.arange(w, dtype=torch.float32),
                          indexing="ij")
    grid = torch.stack([(u + offset_px) / (w - 1) * 2 - 1, (v + offset_px) / (h - 1) * 2 - 1], -1)
    return F.grid_sample(source, grid[None], padding_mode="border", align_corners=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("dataset", type=pathlib.Path)
    parser.add_argument("--split", default="val")
    args = parser.parse_args()
    names = json.loads((args.dataset / "splits.json").read_text())[args.split]
    warped_sum = unwarped_sum = shifted_sum = 0.0
    targets = 0
    for name in names:
        sequence = args.dataset / name
        K = camera_matrix(sequence)
        count = len([p for p in sequence.glob("[0-9]*.png") if p.stem.isdigit()])
        for t in range(1, count - 1):
            (before, _, T0), (target, depth, T1), (after, _, T2) = (frame(sequence, t + k)
                                                                    for k in (-1, 0, 1))
            depth = torch.where(depth > 0, depth, torch.full_like(depth, 1e4))  # nothing: far
            e_before = photometric_error(warp(before, depth, K, np.linalg.inv(T0) @ T1), target)
            e_after = photometric_error(warp(after, depth, K, np.linalg.inv(T2) @ T1), target)
            warped_sum += torch.minimum(e_before, e_after).mean().item()
            unwarped_sum += torch.minimum(photometric_error(before, target),
                                          photometric_error(after, target)).mean().item()
            shifted_sum += torch.minimum(photometric_error(shifted(before, 0.5), target),
                                         photometric_error(shifted(after, 0.5), target)).mean().item()
            targets += 1
    print(f"{args.dataset} {args.split}: {targets} targets; held-out photometric error with the "
          f"true depth and poses {warped_sum / targets:.4f}, with the neighbours not warped "
          f"{unwarped_sum / targets:.4f}, shifted by half a pixel (no geometry) "
          f"{shifted_sum / targets:.4f}")


if __name__ == "__main__":
    main()
