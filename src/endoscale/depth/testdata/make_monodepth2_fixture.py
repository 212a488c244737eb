#!/usr/bin/env python3
"""Writes a Monodepth2 test fixture: random weights under the official parameter names.

The encoder is torchvision's resnet18 wrapped as Monodepth2's ResnetEncoder (so its keys are
"encoder.conv1.weight", ...), with random batch-norm statistics; the decoder is Monodepth2's
DepthDecoder structure (upconv / dispconv blocks in an nn.ModuleList named "decoder"). Both are
saved the way Monodepth2 saves them (encoder.pth also holds height, width, use_stereo), in the
zip format and in the legacy format, next to a test image and PyTorch's disparities for it.

usage: make_monodepth2_fixture.py OUT_DIR [--sizes 320x256,480x384] [--no-export]
"""
import argparse
import os
from collections import OrderedDict

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
import torchvision
from PIL import Image


class ResnetEncoder(nn.Module):
    def __init__(self, normalize=True):
        super().__init__()
        self.encoder = torchvision.models.resnet18(weights=None)
        self.normalize = normalize

    def forward(self, x):
        if self.normalize:
            x = (x - 0.45) / 0.225
        e = self.encoder
        f = [e.relu(e.bn1(e.conv1(x)))]
        f.append(e.layer1(e.maxpool(f[-1])))
        f.append(e.layer2(f[-1]))
        f.append(e.layer3(f[-1]))
        f.append(e.layer4(f[-1]))
        return f


class Conv3x3(nn.Module):
    def __init__(self, cin, cout):
        super().__init__()
        self.pad = nn.ReflectionPad2d(1)
        self.conv = nn.Conv2d(cin, cout, 3)

    def forward(self, x):
        return self.conv(self.pad(x))


class ConvBlock(nn.Module):
    def __init__(self, cin, cout):
        super().__init__()
        self.conv = Conv3x3(cin, cout)
        self.nonlin = nn.ELU(inplace=True)

    def forward(self, x):
        return self.nonlin(self.conv(x))


class DepthDecoder(nn.Module):
    def __init__(self, num_ch_enc=(64, 64, 128, 256, 512), scales=range(4)):
        super().__init__()
        self.scales = scales
        self.num_ch_enc = num_ch_enc
        self.num_ch_dec = (16, 32, 64, 128, 256)
        self.convs = OrderedDict()
        for i in range(4, -1, -1):
            cin = num_ch_enc[-1] if i == 4 else self.num_ch_dec[i + 1]
            self.convs[("upconv", i, 0)] = ConvBlock(cin, self.num_ch_dec[i])
            cin = self.num_ch_dec[i] + (num_ch_enc[i - 1] if i > 0 else 0)
            self.convs[("upconv", i, 1)] = ConvBlock(cin, self.num_ch_dec[i])
        for s in scales:
            self.convs[("dispconv", s)] = Conv3x3(self.num_ch_dec[s], 1)
        self.decoder = nn.ModuleList(list(self.convs.values()))

    def forward(self, features):
        out = {}
        x = features[-1]
        for i in range(4, -1, -1):
            x = self.convs[("upconv", i, 0)](x)
            x = [F.interpolate(x, scale_factor=2, mode="nearest")]
            if i > 0:
                x += [features[i - 1]]
            x = self.convs[("upconv", i, 1)](torch.cat(x, 1))
            if i in self.scales:
                out[("disp", i)] = torch.sigmoid(self.convs[("dispconv", i)](x))
        return out


class Scale0(nn.Module):
    """Encoder + decoder returning the scale-0 disparity (for TorchScript / ONNX export)."""

    def __init__(self, encoder, decoder):
        super().__init__()
        self.encoder, self.decoder = encoder, decoder

    def forward(self, x):
        return self.decoder(self.encoder(x))[("disp", 0)]


def randomize(encoder, decoder, seed):
    torch.manual_seed(seed)
    for m in list(encoder.modules()) + list(decoder.modules()):
        if isinstance(m, nn.BatchNorm2d):
            with torch.no_grad():
                m.weight.uniform_(0.5, 1.5)
                m.bias.normal_(0.0, 0.1)
                m.running_mean.normal_(0.0, 0.1)
                m.running_var.uniform_(0.5, 1.5)
        elif isinstance(m, nn.Conv2d):
            with torch.no_grad():
                nn.init.kaiming_normal_(m.weight, nonlinearity="relu")
                m.weight.mul_(0.7)  # keeps activations in range through 18 random layers
                if m.bias is not None:
                    m.bias.normal_(0.0, 0.05)


def test_image(width, height):
    """A smooth, textured RGB image (uint8), the same for a given size."""
    v, u = np.mgrid[0:height, 0:width].astype(np.float32)
    r = 128 + 100 * np.sin(u / 23.0) * np.cos(v / 31.0)
    g = 100 + 80 * np.cos((u + v) / 41.0)
    b = 90 + 60 * np.sin(np.hypot(u - width / 2, v - height / 2) / 17.0)
    return np.clip(np.stack([r, g, b], -1), 0, 255).astype(np.uint8)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--sizes", default="320x256,480x384")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--no-export", action="store_true", help="skip TorchScript and ONNX")
    args = ap.parse_args()
    torch.set_num_threads(max(1, os.cpu_count() or 1))

    encoder, decoder = ResnetEncoder(), DepthDecoder()
    randomize(encoder, decoder, args.seed)
    encoder.eval()
    decoder.eval()

    enc_state = encoder.state_dict()
    enc_state["height"], enc_state["width"], enc_state["use_stereo"] = 256, 320, False
    for fmt, zipfile in (("zip", True), ("legacy", False)):
        d = os.path.join(args.out, fmt)
        os.makedirs(d, exist_ok=True)
        torch.save(enc_state, os.path.join(d, "encoder.pth"), _use_new_zipfile_serialization=zipfile)
        torch.save(decoder.state_dict(), os.path.join(d, "depth.pth"),
                   _use_new_zipfile_serialization=zipfile)

    for size in args.sizes.split(","):
        w, h = (int(x) for x in size.split("x"))
        rgb = test_image(w, h)
        Image.fromarray(rgb).save(os.path.join(args.out, f"image_{w}x{h}.png"))
        x = torch.from_numpy(rgb).permute(2, 0, 1)[None].float() / 255.0
        with torch.no_grad():
            out = decoder(encoder(x))
        for s in range(4):
            np.save(os.path.join(args.out, f"disp_{w}x{h}_scale{s}.npy"),
                    out[("disp", s)][0, 0].numpy().astype(np.float32))

    if not args.no_export:
        # Exported without the normalisation: the C++ side applies it (--normalize monodepth2).
        raw = Scale0(ResnetEncoder(normalize=False), decoder).eval()
        raw.encoder.load_state_dict(encoder.state_dict())
        w, h = (int(x) for x in args.sizes.split(",")[0].split("x"))
        example = torch.rand(1, 3, h, w)
        with torch.no_grad():
            torch.jit.trace(raw, example).save(os.path.join(args.out, "monodepth2.pt"))
        try:
            torch.onnx.export(raw, example, os.path.join(args.out, "monodepth2.onnx"),
                              opset_version=11, input_names=["image"], output_names=["disp"])
        except Exception as e:  # ONNX export is optional: say why it is missing
            with open(os.path.join(args.out, "onnx_unavailable.txt"), "w") as f:
                f.write(str(e))


if __name__ == "__main__":
    main()
