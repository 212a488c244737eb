"""Reference values for the training losses (losses.h), computed with PyTorch from the
definitions of Monodepth2's paper, on seeded random tensors.

usage: make_losses_fixture.py OUT_DIR

Writes inputs and outputs as float32 .npy: target, source_a, source_b, depth, disparity, K,
axis_angle, translation; ssim, photometric, smoothness, rotation, transform, transform_inverse,
warped_a, min_loss, warped_wins, and grad_disparity (the gradient of the total loss below
with respect to the disparity).
"""
import os
import sys

import numpy as np
import torch
import torch.nn.functional as F


def ssim_dissimilarity(x, y):
    c1, c2 = 0.01 ** 2, 0.03 ** 2
    x = F.pad(x, (1, 1, 1, 1), mode="reflect")
    y = F.pad(y, (1, 1, 1, 1), mode="reflect")
    mu_x, mu_y = F.avg_pool2d(x, 3, 1), F.avg_pool2d(y, 3, 1)
    s_x = F.avg_pool2d(x * x, 3, 1) - mu_x ** 2
    s_y = F.avg_pool2d(y * y, 3, 1) - mu_y ** 2
    s_xy = F.avg_pool2d(x * y, 3, 1) - mu_x * mu_y
    ssim = (2 * mu_x * mu_y + c1) * (2 * s_xy + c2) / ((mu_x ** 2 + mu_y ** 2 + c1) * (s_x + s_y + c2))
    return torch.clamp((1 - ssim) / 2, 0, 1)


def photometric(pred, target):
    return 0.85 * ssim_dissimilarity(pred, target).mean(1, True) + 0.15 * (target - pred).abs().mean(1, True)


def smoothness(disp, img):
    disp = disp / (disp.mean((2, 3), True) + 1e-7)
    gdx = (disp[:, :, :, :-1] - disp[:, :, :, 1:]).abs()
    gdy = (disp[:, :, :-1, :] - disp[:, :, 1:, :]).abs()
    gix = (img[:, :, :, :-1] - img[:, :, :, 1:]).abs().mean(1, True)
    giy = (img[:, :, :-1, :] - img[:, :, 1:, :]).abs().mean(1, True)
    return (gdx * torch.exp(-gix)).mean() + (gdy * torch.exp(-giy)).mean()


def rotation(vec):  # (B, 1, 3) -> (B, 4, 4), Rodrigues
    b = vec.shape[0]
    out = torch.zeros(b, 4, 4, dtype=vec.dtype)
    for i in range(b):
        v = vec[i, 0]
        angle = torch.linalg.norm(v)
        k = v / (angle + 1e-7)
        kx = torch.tensor([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]], dtype=vec.dtype)
        r = torch.eye(3, dtype=vec.dtype) + torch.sin(angle) * kx + (1 - torch.cos(angle)) * kx @ kx
        out[i, :3, :3] = r
        out[i, 3, 3] = 1
    return out


def transform(axis_angle, translation, invert):
    r = rotation(axis_angle)
    t = translation.reshape(-1, 3)
    if invert:
        r = r.transpose(1, 2)
        t = -t
    m = torch.eye(4, dtype=t.dtype).repeat(t.shape[0], 1, 1)
    m[:, :3, 3] = t
    return r @ m if invert else m @ r


def warp(source, depth, k, pose):
    b, _, h, w = source.shape
    v, u = torch.meshgrid(torch.arange(h, dtype=depth.dtype), torch.arange(w, dtype=depth.dtype), indexing="ij")
    pix = torch.stack([u.reshape(-1), v.reshape(-1), torch.ones(h * w, dtype=depth.dtype)], 0)
    rays = torch.linalg.inv(k[:, :3, :3]) @ pix
    p = rays * depth.reshape(b, 1, -1)
    p = torch.cat([p, torch.ones(b, 1, h * w, dtype=depth.dtype)], 1)
    q = (k @ pose)[:, :3] @ p
    uv = q[:, :2] / (q[:, 2:3] + 1e-7)
    grid = torch.stack([uv[:, 0] / (w - 1) * 2 - 1, uv[:, 1] / (h - 1) * 2 - 1], -1).reshape(b, h, w, 2)
    return F.grid_sample(source, grid, mode="bilinear", padding_mode="border", align_corners=True)


def main():
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    rng = np.random.default_rng(3)
    b, h, w = 2, 24, 32
    f = lambda a: torch.tensor(np.asarray(a, dtype=np.float32))
    target = f(rng.random((b, 3, h, w)))
    source_a = f(np.clip(target.numpy() + 0.1 * rng.standard_normal((b, 3, h, w)), 0, 1))
    source_b = f(rng.random((b, 3, h, w)))
    depth = f(rng.uniform(2, 6, (b, 1, h, w)))
    disparity = f(rng.uniform(0.1, 1, (b, 1, h, w)))
    k = torch.zeros(b, 4, 4)
    k[:, 0, 0], k[:, 1, 1], k[:, 0, 2], k[:, 1, 2], k[:, 2, 2], k[:, 3, 3] = 20, 22, 15.5, 11.5, 1, 1
    axis_angle = f(rng.normal(0, 0.05, (b, 1, 3)))
    translation = f(rng.normal(0, 0.1, (b, 1, 3)))

    pose = transform(axis_angle, translation, False)
    warped_a = warp(source_a, depth, k, pose)
    warped_b = warp(source_b, depth, k, pose)
    errors = torch.cat([photometric(source_a, target), photometric(source_b, target),
                        photometric(warped_a, target), photometric(warped_b, target)], 1)
    min_loss, idx = errors.min(1, keepdim=True)

    disp = disparity.clone().requires_grad_(True)
    total = smoothness(disp, target) * 1e-3 + photometric(warp(source_a, 1 / disp, k, pose), target).mean()
    total.backward()

    arrays = dict(target=target, source_a=source_a, source_b=source_b, depth=depth, disparity=disparity, K=k,
                  axis_angle=axis_angle, translation=translation,
                  ssim=ssim_dissimilarity(source_a, target), photometric=photometric(source_a, target),
                  smoothness=smoothness(disparity, target).reshape(1), rotation=rotation(axis_angle),
                  transform=pose, transform_inverse=transform(axis_angle, translation, True),
                  warped_a=warped_a, min_loss=min_loss, warped_wins=(idx >= 2).float(),
                  grad_disparity=disp.grad, total=total.detach().reshape(1))
    for name, a in arrays.items():
        np.save(os.path.join(out, name + ".npy"), a.detach().numpy().astype(np.float32))
    print("wrote", len(arrays), "arrays to", out)


if __name__ == "__main__":
    main()
