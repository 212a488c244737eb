#!/usr/bin/env python3
"""Writes test fixtures of the EndoVis 2017 winners' networks (UNet11, UNet16, AlbuNet,
LinkNet34), with random weights and random batch-norm statistics, and PyTorch's scores
(log-softmax for >1 class, the logit for 1) as .npy, plus the test image.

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

- robot-surgery-segmentation's UNet16 (VGG16 stages as nn.Sequential aliases; DecoderBlock
  with kernel 4), AlbuNet (torchvision resnet34 as `encoder`; conv1 = encoder.conv1, bn1, relu,
  a 2x2 max pool; conv2..conv5 = layer1..4; center = DecoderBlock(512, 512, 256) on pool(conv5);
  dec5 (768, 512, 256), dec4 (512, 512, 256), dec3 (384, 256, 64), dec2 (128, 128, 128), dec1
  (128, 128, 32) without a skip, dec0 = ConvRelu(32, 32); DecoderBlock(is_deconv=False) =
  Upsample(2, bilinear), ConvRelu(in, mid), ConvRelu(mid, out)) and LinkNet34 (the resnet34 a
  local variable: firstconv, firstbn, encoder1..4; DecoderBlockLinkNet = 1x1 conv + BN + ReLU,
  ConvTranspose2d(4, 2, 1) + BN + ReLU, 1x1 conv + BN + ReLU; finaldeconv1 ConvTranspose2d(64,
  32, 3, stride 2), finalconv2 Conv2d(32, 32, 3), finalconv3 Conv2d(32, classes, 2, padding 1)),
  in the training script's wrapper, both formats: <net>_<head>_<format>.pt, scores_<net>_<head>.npy;
- the TernausNet package's UNet16 (DecoderBlockV2, is_deconv=False by default: bilinear), a
  plain state dict: unet16_ternausnet_binary.pt.

Transcribed from the facts of those files (names, layers, kernel sizes), not copied.

usage: make_ternaus_fixtures.py OUT_DIR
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

class UpsampleDecoderBlock(nn.Module):
    """robot-surgery-segmentation's DecoderBlock with is_deconv=False (the TernausNet package's
    DecoderBlockV2 is the same)."""

    def __init__(self, cin, middle, cout):
        super().__init__()
        self.block = nn.Sequential(
            nn.Upsample(scale_factor=2, mode="bilinear", align_corners=False),
            ConvRelu(cin, middle),
            ConvRelu(middle, cout))

    def forward(self, x):
        return self.block(x)


def decoder_block(cin, middle, cout, is_deconv):
    return DecoderBlock(cin, middle, cout) if is_deconv else UpsampleDecoderBlock(cin, middle, cout)


class UNet16(nn.Module):
    """robot-surgery-segmentation's UNet16 (is_deconv=True, log-softmax for > 1 class); with
    is_deconv=False and log_softmax=False, the TernausNet package's."""

    def __init__(self, num_classes=1, num_filters=32, is_deconv=True, log_softmax=True):
        super().__init__()
        self.num_classes = num_classes
        self.apply_log_softmax = log_softmax
        self.pool = nn.MaxPool2d(2, 2)
        self.encoder = torchvision.models.vgg16(weights=None).features
        self.relu = nn.ReLU(inplace=True)
        e, r = self.encoder, self.relu
        self.conv1 = nn.Sequential(e[0], r, e[2], r)
        self.conv2 = nn.Sequential(e[5], r, e[7], r)
        self.conv3 = nn.Sequential(e[10], r, e[12], r, e[14], r)
        self.conv4 = nn.Sequential(e[17], r, e[19], r, e[21], r)
        self.conv5 = nn.Sequential(e[24], r, e[26], r, e[28], r)
        f = num_filters
        self.center = decoder_block(512, f * 8 * 2, f * 8, is_deconv)
        self.dec5 = decoder_block(512 + f * 8, f * 8 * 2, f * 8, is_deconv)
        self.dec4 = decoder_block(512 + f * 8, f * 8 * 2, f * 8, is_deconv)
        self.dec3 = decoder_block(256 + f * 8, f * 4 * 2, f * 2, is_deconv)
        self.dec2 = decoder_block(128 + f * 2, f * 2 * 2, f, is_deconv)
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
        if self.num_classes > 1 and self.apply_log_softmax:
            return F.log_softmax(out, dim=1)
        return out


class AlbuNet(nn.Module):
    """robot-surgery-segmentation's AlbuNet (UNet with a ResNet34 encoder)."""

    def __init__(self, num_classes=1, num_filters=32, is_deconv=False):
        super().__init__()
        self.num_classes = num_classes
        self.pool = nn.MaxPool2d(2, 2)
        self.encoder = torchvision.models.resnet34(weights=None)
        self.relu = nn.ReLU(inplace=True)
        e = self.encoder
        self.conv1 = nn.Sequential(e.conv1, e.bn1, e.relu, self.pool)
        self.conv2 = e.layer1
        self.conv3 = e.layer2
        self.conv4 = e.layer3
        self.conv5 = e.layer4
        f = num_filters
        self.center = decoder_block(512, f * 8 * 2, f * 8, is_deconv)
        self.dec5 = decoder_block(512 + f * 8, f * 8 * 2, f * 8, is_deconv)
        self.dec4 = decoder_block(256 + f * 8, f * 8 * 2, f * 8, is_deconv)
        self.dec3 = decoder_block(128 + f * 8, f * 4 * 2, f * 2, is_deconv)
        self.dec2 = decoder_block(64 + f * 2, f * 2 * 2, f * 2 * 2, is_deconv)
        self.dec1 = decoder_block(f * 2 * 2, f * 2 * 2, f, is_deconv)
        self.dec0 = ConvRelu(f, f)
        self.final = nn.Conv2d(f, num_classes, kernel_size=1)

    def forward(self, x):
        conv1 = self.conv1(x)
        conv2 = self.conv2(conv1)
        conv3 = self.conv3(conv2)
        conv4 = self.conv4(conv3)
        conv5 = self.conv5(conv4)
        center = self.center(self.pool(conv5))
        dec5 = self.dec5(torch.cat([center, conv5], 1))
        dec4 = self.dec4(torch.cat([dec5, conv4], 1))
        dec3 = self.dec3(torch.cat([dec4, conv3], 1))
        dec2 = self.dec2(torch.cat([dec3, conv2], 1))
        dec1 = self.dec1(dec2)
        dec0 = self.dec0(dec1)
        out = self.final(dec0)
        return F.log_softmax(out, dim=1) if self.num_classes > 1 else out


class LinkNetDecoderBlock(nn.Module):
    """robot-surgery-segmentation's DecoderBlockLinkNet."""

    def __init__(self, cin, n_filters):
        super().__init__()
        self.relu = nn.ReLU(inplace=True)
        self.conv1 = nn.Conv2d(cin, cin // 4, 1)
        self.norm1 = nn.BatchNorm2d(cin // 4)
        self.deconv2 = nn.ConvTranspose2d(cin // 4, cin // 4, kernel_size=4, stride=2, padding=1,
                                          output_padding=0)
        self.norm2 = nn.BatchNorm2d(cin // 4)
        self.conv3 = nn.Conv2d(cin // 4, n_filters, 1)
        self.norm3 = nn.BatchNorm2d(n_filters)

    def forward(self, x):
        x = self.relu(self.norm1(self.conv1(x)))
        x = self.relu(self.norm2(self.deconv2(x)))
        return self.relu(self.norm3(self.conv3(x)))


class LinkNet34(nn.Module):
    """robot-surgery-segmentation's LinkNet34."""

    def __init__(self, num_classes=1):
        super().__init__()
        self.num_classes = num_classes
        filters = [64, 128, 256, 512]
        resnet = torchvision.models.resnet34(weights=None)  # a local: not registered
        self.firstconv = resnet.conv1
        self.firstbn = resnet.bn1
        self.firstrelu = resnet.relu
        self.firstmaxpool = resnet.maxpool
        self.encoder1 = resnet.layer1
        self.encoder2 = resnet.layer2
        self.encoder3 = resnet.layer3
        self.encoder4 = resnet.layer4
        self.decoder4 = LinkNetDecoderBlock(filters[3], filters[2])
        self.decoder3 = LinkNetDecoderBlock(filters[2], filters[1])
        self.decoder2 = LinkNetDecoderBlock(filters[1], filters[0])
        self.decoder1 = LinkNetDecoderBlock(filters[0], filters[0])
        self.finaldeconv1 = nn.ConvTranspose2d(filters[0], 32, 3, stride=2)
        self.finalrelu1 = nn.ReLU(inplace=True)
        self.finalconv2 = nn.Conv2d(32, 32, 3)
        self.finalrelu2 = nn.ReLU(inplace=True)
        self.finalconv3 = nn.Conv2d(32, num_classes, 2, padding=1)

    def forward(self, x):
        x = self.firstmaxpool(self.firstrelu(self.firstbn(self.firstconv(x))))
        e1 = self.encoder1(x)
        e2 = self.encoder2(e1)
        e3 = self.encoder3(e2)
        e4 = self.encoder4(e3)
        d4 = self.decoder4(e4) + e3
        d3 = self.decoder3(d4) + e2
        d2 = self.decoder2(d3) + e1
        d1 = self.decoder1(d2)
        f = self.finalrelu1(self.finaldeconv1(d1))
        f = self.finalrelu2(self.finalconv2(f))
        out = self.finalconv3(f)
        return F.log_softmax(out, dim=1) if self.num_classes > 1 else out


def randomised(model, x=None):
    """Random weights in a range that keeps the activations alive. With batch norm, random
    statistics near those of the test input `x` (one pass in training mode gives them; they are
    then perturbed, with random affine parameters), so that no layer's output is normalised by
    statistics that make it vanish or explode."""
    for m in model.modules():
        if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d)):
            nn.init.kaiming_normal_(m.weight, nonlinearity="relu")
            if m.bias is not None:
                nn.init.normal_(m.bias, 0.0, 0.05)
    norms = [m for m in model.modules() if isinstance(m, nn.BatchNorm2d)]
    if norms and x is not None:
        for m in norms:
            m.momentum = None  # a cumulative average: one pass sets the batch's statistics
        model.train()
        with torch.no_grad():
            model(x)
        for m in norms:
            with torch.no_grad():
                m.running_mean += 0.1 * m.running_var.sqrt() * torch.randn_like(m.running_mean)
                m.running_var *= torch.empty_like(m.running_var).uniform_(0.8, 1.25)
                m.weight.uniform_(0.7, 1.3)
                m.bias.normal_(0.0, 0.1)
    return model.eval()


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

    normalised = (x - mean) / std
    # (file stem, model, formats) with the training script's wrapper...
    wrapped = (
        ("unet16_parts", lambda: UNet16(num_classes=4), ("zip", "legacy")),
        ("unet16_binary", lambda: UNet16(num_classes=1), ("zip",)),
        ("albunet_parts", lambda: AlbuNet(num_classes=4), ("zip", "legacy")),
        ("albunet_deconv_instruments", lambda: AlbuNet(num_classes=8, is_deconv=True), ("zip",)),
        ("linknet34_parts", lambda: LinkNet34(num_classes=4), ("zip", "legacy")),
        ("linknet34_binary", lambda: LinkNet34(num_classes=1), ("zip",)),
    )
    for stem, make, formats in wrapped:
        model = randomised(make(), normalised)
        state = nn.DataParallel(model).state_dict()
        for fmt in formats:
            torch.save({"model": state, "epoch": 3, "step": 99},
                       os.path.join(out, f"{stem}_{fmt}.pt"),
                       _use_new_zipfile_serialization=fmt == "zip")
        with torch.no_grad():
            scores = model(normalised)[0].numpy().astype(np.float32)
        np.save(os.path.join(out, f"scores_{stem}.npy"), scores)
    # ...and the TernausNet package's UNet16, a plain state dict.
    model = randomised(UNet16(num_classes=1, is_deconv=False, log_softmax=False))
    torch.save(model.state_dict(), os.path.join(out, "unet16_ternausnet_binary.pt"))
    with torch.no_grad():
        scores = model(normalised)[0].numpy().astype(np.float32)
    np.save(os.path.join(out, "scores_unet16_ternausnet_binary.npy"), scores)


if __name__ == "__main__":
    main()
