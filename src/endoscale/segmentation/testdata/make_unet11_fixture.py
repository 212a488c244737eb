#!/usr/bin/env python3
"""Writes UNet11 test fixtures in both published variants, with random weights and PyTorch's
scores (log-softmax for >1 class, the logit for 1) as .npy, plus the test image.

- robot-surgery-segmentation's models.py (the EndoVis 2017 winners' training code, what users'
  checkpoints come from): `encoder` = torchvision vgg11().features; conv1..conv5 are
  nn.Sequential of its layers and a ReLU (conv3 = encoder[6], relu, encoder[8], relu, ...);
  DecoderBlock(is_deconv=True) = ConvRelu(in, mid), ConvTranspose2d(mid, out, kernel_size=4,
  stride=2, padding=1), ReLU; center = DecoderBlock(256 + 8f, 16f, 8f); the head's classes
  from num_classes. Saved as its train.py saves: torch.save({'model': state_dict of
  nn.DataParallel(model), 'epoch', 'step'}) (keys prefixed "module."), for the three heads (the
  parts head in the legacy format too): unet11_<head>_<format>.pt, scores_<head>.npy.
- the TernausNet package's models.py: conv1, conv2, conv3s, ... are attributes aliasing the
  encoder's layers; its DecoderBlock's ConvTranspose2d has kernel_size=3, stride=2, padding=1,
  output_padding=1; one output channel, no log-softmax. Saved as a plain state dict:
  unet11_ternausnet_binary.pt, scores_ternausnet_binary.npy.

Transcribed from the facts of those files (names, layers, kernel sizes), not copied.

usage: make_unet11_fixture.py OUT_DIR
"""
import os
import sys

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
import torchvision
from PIL import Image

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                "../../depth/testdata"))
from make_monodepth2_fixture import test_image  # noqa: E402


def conv3x3(cin, cout):
    return nn.Conv2d(cin, cout, 3, padding=1)


class ConvRelu(nn.Module):
    def __init__(self, cin, cout):
        super().__init__()
        self.conv = conv3x3(cin, cout)
        self.activation = nn.ReLU(inplace=True)

    def forward(self, x):
        return self.activation(self.conv(x))


class DecoderBlock(nn.Module):
    """robot-surgery-segmentation's, with is_deconv=True (the only setting its UNet11 uses)."""

    def __init__(self, cin, middle, cout):
        super().__init__()
        self.block = nn.Sequential(
            ConvRelu(cin, middle),
            nn.ConvTranspose2d(middle, cout, kernel_size=4, stride=2, padding=1),
            nn.ReLU(inplace=True))

    def forward(self, x):
        return self.block(x)


class UNet11(nn.Module):
    """robot-surgery-segmentation's UNet11."""

    def __init__(self, num_classes=1, num_filters=32):
        super().__init__()
        self.pool = nn.MaxPool2d(2, 2)
        self.num_classes = num_classes
        self.encoder = torchvision.models.vgg11(weights=None).features
        self.relu = nn.ReLU(inplace=True)
        e = self.encoder
        self.conv1 = nn.Sequential(e[0], self.relu)
        self.conv2 = nn.Sequential(e[3], self.relu)
        self.conv3 = nn.Sequential(e[6], self.relu, e[8], self.relu)
        self.conv4 = nn.Sequential(e[11], self.relu, e[13], self.relu)
        self.conv5 = nn.Sequential(e[16], self.relu, e[18], self.relu)
        f = num_filters
        self.center = DecoderBlock(256 + f * 8, f * 8 * 2, f * 8)
        self.dec5 = DecoderBlock(512 + f * 8, f * 8 * 2, f * 8)
        self.dec4 = DecoderBlock(512 + f * 8, f * 8 * 2, f * 4)
        self.dec3 = DecoderBlock(256 + f * 4, f * 4 * 2, f * 2)
        self.dec2 = DecoderBlock(128 + f * 2, f * 2 * 2, f)
        self.dec1 = ConvRelu(64 + f, f)
        self.final = nn.Conv2d(f, num_classes, kernel_size=1)

    def forward(self, x):
        conv1 = self.conv1(x)
        conv2 = self.conv2(self.pool(conv1))
        conv3 = self.conv3(self.pool(conv2))
        conv4 = self.conv4(self.pool(conv3))
        conv5 = self.conv5(self.pool(conv4))
        center = self.center(self.pool(conv5))
        dec5 = self.dec5(torch.cat([center, conv5], 1))
        dec4 = self.dec4(torch.cat([dec5, conv4], 1))
        dec3 = self.dec3(torch.cat([dec4, conv3], 1))
        dec2 = self.dec2(torch.cat([dec3, conv2], 1))
        dec1 = self.dec1(torch.cat([dec2, conv1], 1))
        out = self.final(dec1)
        return F.log_softmax(out, dim=1) if self.num_classes > 1 else out


class TernausDecoderBlock(nn.Module):
    """The TernausNet package's DecoderBlock."""

    def __init__(self, cin, middle, cout):
        super().__init__()
        self.block = nn.Sequential(
            ConvRelu(cin, middle),
            nn.ConvTranspose2d(middle, cout, kernel_size=3, stride=2, padding=1, output_padding=1),
            nn.ReLU(inplace=True))

    def forward(self, x):
        return self.block(x)


class TernausUNet11(nn.Module):
    """The TernausNet package's UNet11 (one output channel)."""

    def __init__(self, num_filters=32):
        super().__init__()
        self.pool = nn.MaxPool2d(2, 2)
        self.encoder = torchvision.models.vgg11(weights=None).features
        self.relu = self.encoder[1]
        self.conv1 = self.encoder[0]
        self.conv2 = self.encoder[3]
        self.conv3s = self.encoder[6]
        self.conv3 = self.encoder[8]
        self.conv4s = self.encoder[11]
        self.conv4 = self.encoder[13]
        self.conv5s = self.encoder[16]
        self.conv5 = self.encoder[18]
        f = num_filters
        self.center = TernausDecoderBlock(f * 8 * 2, f * 8 * 2, f * 8)
        self.dec5 = TernausDecoderBlock(f * (16 + 8), f * 8 * 2, f * 8)
        self.dec4 = TernausDecoderBlock(f * (16 + 8), f * 8 * 2, f * 4)
        self.dec3 = TernausDecoderBlock(f * (8 + 4), f * 4 * 2, f * 2)
        self.dec2 = TernausDecoderBlock(f * (4 + 2), f * 2 * 2, f)
        self.dec1 = ConvRelu(f * (2 + 1), f)
        self.final = nn.Conv2d(f, 1, kernel_size=1)

    def forward(self, x):
        conv1 = self.relu(self.conv1(x))
        conv2 = self.relu(self.conv2(self.pool(conv1)))
        conv3s = self.relu(self.conv3s(self.pool(conv2)))
        conv3 = self.relu(self.conv3(conv3s))
        conv4s = self.relu(self.conv4s(self.pool(conv3)))
        conv4 = self.relu(self.conv4(conv4s))
        conv5s = self.relu(self.conv5s(self.pool(conv4)))
        conv5 = self.relu(self.conv5(conv5s))
        center = self.center(self.pool(conv5))
        dec5 = self.dec5(torch.cat([center, conv5], 1))
        dec4 = self.dec4(torch.cat([dec5, conv4], 1))
        dec3 = self.dec3(torch.cat([dec4, conv3], 1))
        dec2 = self.dec2(torch.cat([dec3, conv2], 1))
        dec1 = self.dec1(torch.cat([dec2, conv1], 1))
        return self.final(dec1)


def randomised(model):
    """Random weights in a range that keeps the activations alive."""
    for m in model.modules():
        if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d)):
            nn.init.kaiming_normal_(m.weight, nonlinearity="relu")
            nn.init.normal_(m.bias, 0.0, 0.05)
    return model


def main():
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    torch.manual_seed(11)
    w, h = 320, 256
    rgb = test_image(w, h)
    Image.fromarray(rgb).save(os.path.join(out, "image.png"))
    x = torch.from_numpy(rgb).permute(2, 0, 1)[None].float() / 255.0
    mean = torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1)
    std = torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1)
    for head, classes in (("binary", 1), ("parts", 4), ("instruments", 8)):
        model = randomised(UNet11(num_classes=classes).eval())
        state = nn.DataParallel(model).state_dict()
        formats = (("zip", True), ("legacy", False)) if head == "parts" else (("zip", True),)
        for fmt, zipfile in formats:
            torch.save({"model": state, "epoch": 5, "step": 1234},
                       os.path.join(out, f"unet11_{head}_{fmt}.pt"),
                       _use_new_zipfile_serialization=zipfile)
        with torch.no_grad():
            scores = model((x - mean) / std)[0].numpy().astype(np.float32)
        np.save(os.path.join(out, f"scores_{head}.npy"), scores)
    model = randomised(TernausUNet11().eval())
    torch.save(model.state_dict(), os.path.join(out, "unet11_ternausnet_binary.pt"))
    with torch.no_grad():
        scores = model((x - mean) / std)[0].numpy().astype(np.float32)
    np.save(os.path.join(out, "scores_ternausnet_binary.npy"), scores)


if __name__ == "__main__":
    main()
