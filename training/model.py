"""The U-Net of Jenny et al. (2020), §3.1: elevation tile in, shading tile out.

Five 2x max-pool steps down and five up-sampling steps up, two 3x3 convolutions with ReLU per
level, skip connections, dropout at every level rising towards the innermost, He initialisation.
Deviations from the paper: BatchNorm after every convolution (without it this small pair trained
into dead ReLUs and flat tones; at export it folds into the conv); the filters per level are set
one by one instead of doubling (multiples of 16 suit the CPU's vector width, and the deep levels
cost as much per cell as the first), and up-sampling is a 1x1 convolution followed by
nearest-neighbour doubling, which onnxruntime keeps in its fast blocked layout, where a transposed
convolution forces layout changes (the paper's is `upsampling="transposed"`).

`SlopeShading` (the default, a deviation): the U-Net also sees fixed slope features of its
input and learns a correction to a Lambert shading, instead of learning slopes from scratch.
"""

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from relief_shading_plugin.core.slope import HORN_EAST, HORN_NORTH, lambert
from training.bands import DETAIL_SIGMAS, blur, bandpass
from training.detail import DRAWER_MARGIN, DetailDrawer, DetailGain

LEVELS = 5   # pooling steps: input sides must be multiples of 2**5 = 32


def conv_block(c_in, c_out, dropout, padding_mode="zeros"):
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, padding=1, bias=False, padding_mode=padding_mode), nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
        nn.Conv2d(c_out, c_out, 3, padding=1, bias=False, padding_mode=padding_mode), nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True), nn.Dropout(dropout))


class NearestUp(nn.Module):
    def __init__(self, c_in, c_out):
        super().__init__()
        self.conv = nn.Conv2d(c_in, c_out, 1)

    def forward(self, x):
        return F.interpolate(self.conv(x), scale_factor=2, mode="nearest")


def up_step(c_in, c_out, upsampling):
    if upsampling == "transposed":
        return nn.ConvTranspose2d(c_in, c_out, 2, stride=2)
    if upsampling == "nearest":
        return NearestUp(c_in, c_out)
    raise ValueError(f"upsampling must be 'nearest' or 'transposed', not {upsampling!r}")


def inner(image, border):
    """The image less `border` cells on each side."""
    return image[..., border:image.shape[-2] - border, border:image.shape[-1] - border]


class UNet(nn.Module):
    """len(channels) levels, one pooling step between each two. `padding_mode` "replicate": the
    convolutions see a tile's outermost cells repeated beyond its edge instead of zeros, so flat land
    gives the same features, and the same tone, all over a tile (zeros darken it near the tile's edges,
    which shows as a grid of tile overlaps on the sea)."""

    def __init__(self, channels=(16, 16, 32, 32, 64, 64), max_dropout=0.2, in_channels=1, upsampling="nearest",
                 padding_mode="zeros"):
        super().__init__()
        levels = len(channels)
        rates = [max_dropout * (i + 1) / levels for i in range(levels)]
        self.down = nn.ModuleList()
        c_prev = in_channels
        for c, p in zip(channels, rates):
            self.down.append(conv_block(c_prev, c, p, padding_mode))
            c_prev = c
        deep, shallow = channels[:0:-1], channels[-2::-1]   # each up step: from a level to the one above
        self.up = nn.ModuleList(up_step(c, s, upsampling) for c, s in zip(deep, shallow))
        self.merge = nn.ModuleList(conv_block(2 * s, s, p, padding_mode) for s, p in zip(shallow, reversed(rates[:-1])))
        self.head = nn.Conv2d(channels[0], 1, 1)
        for m in self.modules():
            if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d)):
                nn.init.kaiming_normal_(m.weight, nonlinearity="relu")   # He et al.
                if m.bias is not None:
                    nn.init.zeros_(m.bias)
        nn.init.constant_(self.head.bias, 0.5)   # start at mid grey, not black

    def forward(self, x, border=0):
        """Unclipped shading of the tile less `border` cells on each side (the loss sees it before
        clipping, so gradients do not vanish for values beyond [0, 1]; `Shader` clips)."""
        skips = []
        for i, block in enumerate(self.down):
            x = block(x if i == 0 else nn.functional.max_pool2d(x, 2))
            skips.append(x)
        for up, merge, skip in zip(self.up, self.merge, reversed(skips[:-1])):
            x = merge(torch.cat([up(x), skip], dim=1))
        return inner(self.head(x), border)


class SlopeShading(nn.Module):
    """The U-Net fed with the elevation, its Horn gradients and Lambert shadings lit from the
    upper left and from `lights` (azimuths, the way multidirectional hillshades bring out detail
    on every side), all fixed, not learnt; it outputs the Lambert shading lit from 315 degrees
    (with a learnt tone) plus its own correction.

    With `detail_mix`, the detail band of that shading (`bandpass`, 10 - 80 m on 10 m cells) is
    taken instead from a learnt linear mix of the fixed Lambert shadings: the U-Net draws the broad
    forms and the light on each slope, the mix the gullies and crests. With `broad` as well, the
    output is the mix plus the U-Net's shading minus the mix blurred to the band's upper sigma
    (80 m): everything finer than 80 m, crisp to the cell, comes from the mix, and what the coarse
    U-Net draws on its 2 x 2 cells can no longer show as steps. With 6 km2 to learn from,
    the U-Net's own detail does not carry over to new terrain (r_detail 0.39 on the validation
    strip), while a mix fitted on the training region does (0.52).

    With so little manual relief to learn from, the network starts from a plain shading and
    spends its training on the cartographer's generalisation and local light.

    With `draw` (a number of filters), a small nonlinear stage after all that (`DetailDrawer`) redraws
    the detail at the output's cells from the Lambert shadings, the shading so far and the terrain's
    curvature: the light mix is linear, so it can only shade a soft DEM's rounded crest as a ramp; the
    drawer can turn that ramp into the sharp change from light to shadow the cartographer draws.

    With `detail_gain` (a number of filters), the detail gets a gain per cell that adapts to the input
    (`DetailGain`): the light mix is linear, so it passes a soft DEM's softness on; the gain, seen from
    how much fine and edge contrast the mix finds around each cell, turns it up where the input is soft.

    `gain` turns steps of normalised elevation per cell into slopes: the training data's
    elevation range over its cell size, so that slopes are true on the training relief. As in the
    paper, other DEMs get more or less contrast with their elevation range (K_MIN, K_MAX).
    """

    def __init__(self, channels=(16, 16, 32, 32, 64, 64), max_dropout=0.2, gain=100.0, lights=(),
                 upsampling="nearest", detail_mix=False, coarse=False, broad=False, draw=0, padding_mode="zeros",
                 detail_gain=0, draw_pointwise=False):
        super().__init__()
        if broad and not detail_mix:
            raise ValueError("broad (the U-Net draws only the broad forms) needs detail_mix for the detail")
        self.broad = broad
        if len(channels) + coarse != LEVELS + 1:
            raise ValueError(f"channels needs {LEVELS + 1 - coarse} filter counts, one per level"
                             f"{' (the coarse U-Net has no full-resolution level)' if coarse else ''}, "
                             f"not {list(channels)}")
        self.coarse = coarse
        kernels = torch.from_numpy(np.stack([HORN_EAST, HORN_NORTH])[:, None] * gain)
        self.register_buffer("gradient", kernels.float())
        self.lights = tuple(lights)
        self.unet = UNet(channels, max_dropout, in_channels=4 + len(self.lights), upsampling=upsampling,
                         padding_mode=padding_mode)
        nn.init.zeros_(self.unet.head.weight)   # start as the Lambert shading itself
        nn.init.zeros_(self.unet.head.bias)
        self.tone = nn.Parameter(torch.tensor([1.0, 0.07]))   # scale and offset of the Lambert tone
        self.mix = nn.Conv2d(1 + len(self.lights), 1, 1) if detail_mix else None
        if detail_mix:   # start with the detail of the Lambert shading from 315 degrees
            nn.init.zeros_(self.mix.weight)
            nn.init.zeros_(self.mix.bias)
            with torch.no_grad():
                self.mix.weight[0, 0] = 1.0
        self.drawer = DetailDrawer(1 + len(self.lights), draw, padding_mode, draw_pointwise) if draw else None
        if detail_gain and not broad:
            raise ValueError("detail_gain scales the detail of the light mix: it needs broad and detail_mix")
        self.detail_gain = DetailGain(1 + len(self.lights), detail_gain, padding_mode) if detail_gain else None

    def slopes_and_lights(self, z):
        """Horn gradients (east, north) and the Lambert shadings, lit from 315 degrees first."""
        pq = F.conv2d(F.pad(z, (1, 1, 1, 1), mode="replicate"), self.gradient)
        p, q = pq[:, :1], pq[:, 1:]
        return pq, torch.cat([lambert(p, q, azimuth) for azimuth in (315,) + self.lights], 1)

    def forward(self, z, border=0):
        """The shading of the tile less `border` cells on each side."""
        pq, lights = self.slopes_and_lights(z)
        lit = lights[:, :1]
        features = torch.cat([z, pq, lights], 1)
        if self.coarse:   # the U-Net on cells twice as large: broad forms only, the mix adds the detail
            correction = F.interpolate(self.unet(F.avg_pool2d(features, 2)), scale_factor=2, mode="bilinear")
        else:
            correction = self.unet(features)
        shading = correction + self.tone[0] * lit + self.tone[1]
        if self.mix is None:
            return inner(shading, border)
        if self.detail_gain is not None:
            shading = self.detail_gain(blur(shading, max(DETAIL_SIGMAS)), self.mix(lights), lights)
        elif self.broad:   # nothing finer than the band's upper sigma from the U-Net: no steps of its cells
            mix = self.mix(lights)
            shading = mix + blur(shading - mix, max(DETAIL_SIGMAS))
        else:
            shading = shading + bandpass(self.mix(lights) - shading)
        if self.drawer is None:
            return inner(shading, border)
        # the drawer's features on the whole tile, the drawing only where the output needs it (and its reach)
        features = self.drawer.features(shading, lights, pq)
        keep = max(border - DRAWER_MARGIN, 0)
        return inner(self.drawer(inner(shading, keep), inner(features, keep)), border - keep)


def network(cfg, z_range):
    """The network of a configuration, its slope features scaled to the training elevations."""
    if cfg.slope_features:
        return SlopeShading(cfg.channels, cfg.max_dropout, (z_range[1] - z_range[0]) / cfg.cell_size, cfg.lights,
                            cfg.upsampling, cfg.detail_mix, cfg.coarse_unet, cfg.broad_unet, cfg.draw, cfg.padding,
                            cfg.detail_gain, cfg.draw_pointwise)
    if len(cfg.channels) != LEVELS + 1 or cfg.coarse_unet:
        raise ValueError(f"The plain U-Net has {LEVELS + 1} full-resolution levels: channels {list(cfg.channels)}")
    return UNet(cfg.channels, cfg.max_dropout, upsampling=cfg.upsampling, padding_mode=cfg.padding)


class Shader(nn.Module):
    """What the ONNX model contains: the U-Net, the central crop and the clip to [0, 1]."""

    def __init__(self, unet, border):
        super().__init__()
        self.unet, self.border = unet, border

    def forward(self, elevation):
        return self.unet(elevation, self.border).clamp(0.0, 1.0)
