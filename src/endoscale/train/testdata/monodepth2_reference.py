#!/usr/bin/env python3
"""Monodepth2's training networks and step in PyTorch, the reference for `endoscale train depth`.

  check DIR     loads DIR/{encoder,depth,pose_encoder,pose}.pth (as SaveMonodepth2 writes them)
                strictly into Monodepth2's module structure (torchvision resnet18 under
                "encoder.", DepthDecoder, PoseDecoder), runs them on DIR/input_*.npy and
                compares with the C++ outputs DIR/cpp_*.npy; exits 1 on a mismatch.
  write DIR     writes the four networks, seeded, with random batch-norm statistics, as
                Monodepth2's trainer saves them (save_model: each state_dict with torch.save,
                encoder.pth with "height", "width", "use_stereo"), the inputs DIR/input_*.npy
                and PyTorch's outputs DIR/ref_*.npy: what `train depth --init` must load and
                reproduce.
  bench         times the training step (depth + pose networks, the losses of train/losses.h at
                4 scales) at --size with --batch and prints "samples_per_second <x>".
"""
import argparse
import os
import sys
import time

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
import torchvision

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "..", "depth", "testdata"))
from make_losses_fixture import photometric, smoothness, transform, warp  # noqa: E402
from make_monodepth2_fixture import DepthDecoder  # noqa: E402
from make_monodepth2_fixture import ResnetEncoder as FixtureEncoder  # noqa: E402


class ResnetEncoder(FixtureEncoder):
    """Monodepth2's ResnetEncoder for `images` stacked RGB images, from scratch."""

    def __init__(self, images=1):
        super().__init__(normalize=True)
        if images != 1:
            self.encoder.conv1 = nn.Conv2d(3 * images, 64, 7, 2, 3, bias=False)


class PoseDecoder(nn.Module):
    """Monodepth2's PoseDecoder(num_ch_enc, num_input_features=1, num_frames_to_predict_for=2)."""

    def __init__(self):
        super().__init__()
        self.net = nn.ModuleList([nn.Conv2d(512, 256, 1), nn.Conv2d(256, 256, 3, 1, 1),
                                  nn.Conv2d(256, 256, 3, 1, 1), nn.Conv2d(256, 12, 1)])

    def forward(self, features):
        x = F.relu(self.net[0](features[-1]))
        x = F.relu(self.net[1](x))
        x = F.relu(self.net[2](x))
        x = self.net[3](x).mean(3).mean(2)
        x = 0.01 * x.view(-1, 2, 1, 6)
        return x[..., :3], x[..., 3:]


def load_strict(module, path):
    state = torch.load(path, map_location="cpu")
    for extra in ("height", "width", "use_stereo"):
        state.pop(extra, None)
    module.load_state_dict(state, strict=True)  # raises on a missing or unexpected key


def check(directory):
    enc, dec, penc, pdec = ResnetEncoder(1), DepthDecoder(), ResnetEncoder(2), PoseDecoder()
    for module, name in ((enc, "encoder"), (dec, "depth"), (penc, "pose_encoder"), (pdec, "pose")):
        load_strict(module, os.path.join(directory, name + ".pth"))
        module.eval()
    meta = torch.load(os.path.join(directory, "encoder.pth"))
    assert "height" in meta and "width" in meta and meta["use_stereo"] is False, "encoder extras"
    frames = [torch.from_numpy(np.load(os.path.join(directory, f"input_{k}.npy"))) for k in range(3)]
    with torch.no_grad():
        disp = dec(enc(frames[1]))
        axis_angle, translation = pdec(penc(torch.cat([frames[1], frames[2]], 1)))
    worst = 0.0
    outputs = {f"disp{s}": disp[("disp", s)] for s in range(4)}
    outputs["axis_angle"], outputs["translation"] = axis_angle, translation
    for name, value in outputs.items():
        cpp = np.load(os.path.join(directory, f"cpp_{name}.npy"))
        ref = value.numpy().reshape(cpp.shape)
        err = float(np.abs(cpp - ref).max() / (np.abs(ref).max() + 1e-12))
        print(f"{name}: shape {cpp.shape}, max |C++ - PyTorch| / max |PyTorch| = {err:.2e}")
        worst = max(worst, err)
    return 0 if worst < 1e-4 else 1


def write(directory, height=64, width=96, seed=7):
    torch.manual_seed(seed)
    os.makedirs(directory, exist_ok=True)
    models = {"encoder": ResnetEncoder(1), "depth": DepthDecoder(),
              "pose_encoder": ResnetEncoder(2), "pose": PoseDecoder()}
    for model in models.values():
        for m in model.modules():  # statistics other than the defaults, so that loading shows
            if isinstance(m, nn.BatchNorm2d):
                m.running_mean.uniform_(-0.1, 0.1)
                m.running_var.uniform_(0.5, 1.5)
                m.num_batches_tracked.fill_(17)
        model.eval()
    for name, model in models.items():  # Monodepth2's Trainer.save_model
        to_save = model.state_dict()
        if name == "encoder":
            to_save["height"] = height
            to_save["width"] = width
            to_save["use_stereo"] = False
        torch.save(to_save, os.path.join(directory, name + ".pth"))
    frames = [torch.rand(1, 3, height, width) for _ in range(3)]
    for k, f in enumerate(frames):
        np.save(os.path.join(directory, f"input_{k}.npy"), f.numpy())
    with torch.no_grad():
        disp = models["depth"](models["encoder"](frames[1]))
        axis_angle, translation = models["pose"](models["pose_encoder"](torch.cat(frames[1:], 1)))
    for s in range(4):
        np.save(os.path.join(directory, f"ref_disp{s}.npy"), disp[("disp", s)].numpy())
    np.save(os.path.join(directory, "ref_axis_angle.npy"), axis_angle.numpy())
    np.save(os.path.join(directory, "ref_translation.npy"), translation.numpy())


def bench(size, batch, steps, threads):
    torch.set_num_threads(threads)
    torch.manual_seed(1)
    w, h = (int(v) for v in size.split("x"))
    enc, dec, penc, pdec = ResnetEncoder(1), DepthDecoder(), ResnetEncoder(2), PoseDecoder()
    params = [p for m in (enc, dec, penc, pdec) for p in m.parameters()]
    opt = torch.optim.Adam(params, lr=1e-4)
    frames = [torch.rand(batch, 3, h, w) for _ in range(3)]
    k = torch.eye(4).repeat(batch, 1, 1)
    k[:, 0, 0] = k[:, 1, 1] = 0.8 * w
    k[:, 0, 2], k[:, 1, 2] = w / 2, h / 2
    min_disp, max_disp = 1 / 100, 1 / 0.1

    def step():
        disps = dec(enc(frames[1]))
        poses = []
        for src in (0, 2):
            pair = torch.cat([frames[0], frames[1]] if src == 0 else [frames[1], frames[2]], 1)
            aa, tr = pdec(penc(pair))
            poses.append(transform(aa[:, 0], tr[:, 0], src == 0))
        loss = 0
        for s in range(4):
            disp = F.interpolate(disps[("disp", s)], (h, w), mode="bilinear", align_corners=False)
            depth = 1 / (min_disp + (max_disp - min_disp) * disp)
            warped = [warp(frames[src], depth, k, poses[i]) for i, src in enumerate((0, 2))]
            errors = [photometric(wp, frames[1]) for wp in warped]
            identity = [photometric(frames[src], frames[1]) + torch.randn(batch, 1, h, w) * 1e-5
                        for src in (0, 2)]
            per_pixel, _ = torch.min(torch.cat(identity + errors, 1), 1)
            colour = frames[1] if s == 0 else F.adaptive_avg_pool2d(frames[1], disps[("disp", s)].shape[2:])
            loss = loss + per_pixel.mean() + 1e-3 / 2 ** s * smoothness(disps[("disp", s)], colour)
        loss = loss / 4
        opt.zero_grad()
        loss.backward()
        opt.step()

    step()  # warm-up
    start = time.perf_counter()
    for _ in range(steps):
        step()
    print(f"samples_per_second {steps * batch / (time.perf_counter() - start):.4f}")


def main():
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="command", required=True)
    c = sub.add_parser("check")
    c.add_argument("directory")
    w = sub.add_parser("write")
    w.add_argument("directory")
    b = sub.add_parser("bench")
    b.add_argument("--size", default="320x256")
    b.add_argument("--batch", type=int, default=4)
    b.add_argument("--steps", type=int, default=3)
    b.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args()
    if args.command == "check":
        sys.exit(check(args.directory))
    if args.command == "write":
        write(args.directory)
        return
    bench(args.size, args.batch, args.steps, args.threads)


if __name__ == "__main__":
    main()
