#!/usr/bin/env python3
"""Writes relative maps with the errors a real network's have, from a rendered sequence's true
depth: DST/<stem>.tiff (float32) for every SRC/<stem>.depth.tiff.

  network_like_relative.py SRC DST KIND SEED
KIND: depth     D = c z * e(u, v) * (1 + n)          (a scale-consistent depth network)
      disparity D = c / z * e(u, v) * (1 + n)        (Monodepth2 and its kind)
      affine    D = (c / z + b) * (1 + n)            (affine-invariant: MiDaS, Depth Anything)
c is drawn once per sequence (the unknown scale), b once per frame (the unknown shift);
e(u, v) is a smooth error field of about 3 % (a tilt and two low-frequency waves, new each
frame) and n 1 % pixel noise. Pixels without depth get 0.
"""
import os
import sys

import numpy as np
from PIL import Image

src, dst, kind, seed = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
rng = np.random.default_rng(seed)
os.makedirs(dst)
c = rng.uniform(0.5, 2.0) * (0.01 if kind == "depth" else 40.0)
for name in sorted(os.listdir(src)):
    if not name.endswith(".depth.tiff"):
        continue
    z = np.array(Image.open(os.path.join(src, name)), dtype=np.float64)
    h, w = z.shape
    v, u = np.mgrid[0:h, 0:w]
    x, y = u / w - 0.5, v / h - 0.5
    tilt = rng.normal(0, 0.03, 2)
    waves = sum(rng.normal(0, 0.01) * np.sin(2 * np.pi * (rng.uniform(0.5, 1.5) * x * np.cos(a) +
                                                        rng.uniform(0.5, 1.5) * y * np.sin(a)) +
                                             rng.uniform(0, 2 * np.pi))
                for a in rng.uniform(0, np.pi, 2))
    smooth = 1 + tilt[0] * x + tilt[1] * y + waves
    noise = 1 + rng.normal(0, 0.01, z.shape)
    valid = z > 0
    zs = np.where(valid, z, 1.0)
    if kind == "depth":
        d = c * zs * smooth * noise
    elif kind == "disparity":
        d = c / zs * smooth * noise
    elif kind == "affine":
        d = (c / zs + rng.uniform(0.1, 0.5) * c / 60.0) * noise
    else:
        sys.exit("KIND must be depth, disparity or affine")
    d = np.where(valid, d, 0).astype(np.float32)
    Image.fromarray(d).save(os.path.join(dst, name.replace(".depth.tiff", ".tiff")))
