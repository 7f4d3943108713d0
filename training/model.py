"""The U-Net of Jenny et al. (2020), §3.1: elevation tile in, shading tile out.

Five 2x max-pool steps down and five transposed-convolution steps up, two 3x3 convolutions
with ReLU per level, skip connections, dropout at every level rising towards the innermost,
He initialisation. Deviation from the paper: BatchNorm after every convolution (without it
this small pair trained into dead ReLUs and flat tones; at export it folds into the conv).

`SlopeShading` (the default, a deviation): the U-Net also sees fixed slope features of its
input and learns a correction to a Lambert shading, instead of learning slopes from scratch.
"""
import math

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from relief_shading_plugin.core.slope import HORN_EAST, HORN_NORTH

LEVELS = 5   # pooling steps: input sides must be multiples of 2**5 = 32


def conv_block(c_in, c_out, dropout):
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, padding=1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True),
        nn.Conv2d(c_out, c_out, 3, padding=1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True),
        nn.Dropout(dropout))


class UNet(nn.Module):
    def __init__(self, width=8, max_dropout=0.2, in_channels=1):
        super().__init__()
        channels = [width * 2 ** i for i in range(LEVELS + 1)]            # 8, 16, ... 256
        rates = [max_dropout * (i + 1) / (LEVELS + 1) for i in range(LEVELS + 1)]
        self.down = nn.ModuleList()
        c_prev = in_channels
        for c, p in zip(channels, rates):
            self.down.append(conv_block(c_prev, c, p))
            c_prev = c
        self.up = nn.ModuleList(nn.ConvTranspose2d(c, c // 2, 2, stride=2) for c in reversed(channels[1:]))
        self.merge = nn.ModuleList(conv_block(c, c // 2, p)
                                   for c, p in zip(reversed(channels[1:]), reversed(rates[:-1])))
        self.head = nn.Conv2d(width, 1, 1)
        for m in self.modules():
            if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d)):
                nn.init.kaiming_normal_(m.weight, nonlinearity="relu")   # He et al.
                if m.bias is not None:
                    nn.init.zeros_(m.bias)
        nn.init.constant_(self.head.bias, 0.5)   # start at mid grey, not black

    def forward(self, x):
        """Unclipped shading of the whole tile (the loss sees it before clipping, so gradients
        do not vanish for values beyond [0, 1]; `Shader` clips)."""
        skips = []
        for i, block in enumerate(self.down):
            x = block(x if i == 0 else nn.functional.max_pool2d(x, 2))
            skips.append(x)
        for up, merge, skip in zip(self.up, self.merge, reversed(skips[:-1])):
            x = merge(torch.cat([up(x), skip], dim=1))
        return self.head(x)


class SlopeShading(nn.Module):
    """The U-Net fed with the elevation, its Horn gradients and a Lambert shading lit from the
    upper left, all fixed, not learnt; it outputs that Lambert shading (with a learnt tone) plus its
    own correction. With so little manual relief to learn from, the network starts from a plain
    shading and spends its training on the cartographer's generalisation and local light.

    `gain` turns steps of normalised elevation per cell into slopes: the training data's
    elevation range over its cell size, so that slopes are true on the training relief. As in the
    paper, other DEMs get more or less contrast with their elevation range (K_MIN, K_MAX).
    """

    def __init__(self, width=8, max_dropout=0.2, gain=100.0):
        super().__init__()
        kernels = torch.from_numpy(np.stack([HORN_EAST, HORN_NORTH])[:, None] * gain)
        self.register_buffer("gradient", kernels.float())
        self.unet = UNet(width, max_dropout, in_channels=4)
        nn.init.zeros_(self.unet.head.weight)   # start as the Lambert shading itself
        nn.init.zeros_(self.unet.head.bias)
        self.tone = nn.Parameter(torch.tensor([1.0, 0.07]))   # scale and offset of the Lambert tone

    def forward(self, z):
        pq = F.conv2d(F.pad(z, (1, 1, 1, 1), mode="replicate"), self.gradient)
        p, q = pq[:, :1], pq[:, 1:]
        # n . l for the normal (-p, -q, 1) and light from azimuth 315, altitude 45 degrees
        lit = (0.5 * p - 0.5 * q + math.sqrt(0.5)) / torch.sqrt(1 + p * p + q * q)
        return self.unet(torch.cat([z, pq, lit], 1)) + self.tone[0] * lit + self.tone[1]


def network(cfg, z_range):
    """The network of a configuration, its slope features scaled to the training elevations."""
    if cfg.slope_features:
        return SlopeShading(cfg.width, cfg.max_dropout, (z_range[1] - z_range[0]) / cfg.cell_size)
    return UNet(cfg.width, cfg.max_dropout)


class Shader(nn.Module):
    """What the ONNX model contains: the U-Net, the central crop and the clip to [0, 1]."""

    def __init__(self, unet, border):
        super().__init__()
        self.unet, self.border = unet, border

    def forward(self, elevation):
        b = self.border
        return self.unet(elevation)[..., b:-b, b:-b].clamp(0.0, 1.0)
