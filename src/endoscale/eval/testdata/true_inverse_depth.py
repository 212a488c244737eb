#!/usr/bin/env python3
"""Writes an ideal relative depth for `run`: the true inverse depth of every SRC/<stem>.depth.tiff
as DST/<stem>.npy (float32, 0 where the depth is unknown).

usage: true_inverse_depth.py SRC DST
"""
import os
import sys

import numpy as np
from PIL import Image

src, dst = sys.argv[1], sys.argv[2]
os.makedirs(dst)
for name in sorted(os.listdir(src)):
    if name.endswith(".depth.tiff"):
        z = np.array(Image.open(os.path.join(src, name)), dtype=np.float32)
        disparity = np.where(z > 0, 1.0 / np.maximum(z, 1e-6), 0).astype(np.float32)
        np.save(os.path.join(dst, name.replace(".depth.tiff", ".npy")), disparity)
