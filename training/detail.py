"""The stages after the broad U-Net and the light mix that work at the output's own cells.

`DetailGain` turns the mix's detail up or down per cell; it is linear in the mix, so it can only
scale the ramps a soft DEM gives. `DetailDrawer` is nonlinear: from the Lambert shadings, the
shading so far and the terrain's curvature (ridge lines curve down, valley lines up) it redraws the
detail, so that it can turn the ramp across a rounded crest into the sharp change from light to
shadow that a cartographer draws at that crest.
"""
import torch
import torch.nn as nn
import torch.nn.functional as F

from training.bands import DETAIL_SIGMAS, EDGE_SIGMAS, blur

GAIN_CELLS = 4       # the gain is predicted on cells 4 x 4 times larger: it varies with the terrain, not per cell
GAIN_LIMITS = (-1.0, 2.0)   # log gain: the detail between e^-1 and e^2 times the mix's


class DetailGain(nn.Module):
    """broad + g_detail * (mix - blur_8 mix) + (g_edge - 1) * (mix - blur_2 mix): the light mix's detail
    band (10 - 80 m on 10 m cells) and its edge band (crests and gullies, finer than 20 m) each turned up
    or down per cell by a gain that a small network predicts from the Lambert shadings and from the
    mix's local energy in both bands (a soft DEM: little edge energy for its detail energy). Both
    gains start at 1, where this is the broad U-Net's shading: mix + blur_8(shading - mix)."""

    def __init__(self, lights, filters, padding_mode):
        super().__init__()
        conv = lambda c_in, c_out, dilation=1: nn.Conv2d(c_in, c_out, 3, padding=dilation, dilation=dilation,
                                                        padding_mode=padding_mode)
        last = conv(filters, 2)
        nn.init.zeros_(last.weight)
        nn.init.zeros_(last.bias)
        self.net = nn.Sequential(conv(lights + 2, filters), nn.ReLU(inplace=True), conv(filters, filters, 2),
                                 nn.ReLU(inplace=True), last)

    def forward(self, broad, mix, lights):
        detail = mix - blur(mix, max(DETAIL_SIGMAS))
        edge = mix - blur(mix, max(EDGE_SIGMAS))
        energy = lambda band: torch.log(F.avg_pool2d(band.square(), GAIN_CELLS) + 1e-6)
        features = torch.cat([F.avg_pool2d(lights, GAIN_CELLS), energy(detail), energy(edge)], 1)
        gains = F.interpolate(self.net(features), scale_factor=GAIN_CELLS, mode="bilinear").clamp(*GAIN_LIMITS).exp()
        return broad + gains[:, :1] * detail + (gains[:, 1:] - 1) * edge


CURVATURE_SIGMAS = (1, 2)   # cells: the terrain's curvature at the scale of crests and of small landforms
DRAWER_DILATIONS = (1, 2, 4)   # three 3 x 3 convolutions, ever wider: each cell sees 7 cells around it
DRAWER_REACH = sum(DRAWER_DILATIONS)
DRAWER_MARGIN = DRAWER_REACH + 1   # cells of context the drawer keeps around the part it draws


def curvatures(slopes):
    """The Laplacian of the terrain at each of CURVATURE_SIGMAS, from its slopes (east, north gradient
    in slope units): change of slope per cell, negative on ridges, positive in valleys, softly limited
    to -1 .. 1 (cliffs would otherwise rule the features)."""
    p, q = slopes[:, :1], slopes[:, 1:]
    laplacians = []
    for sigma in CURVATURE_SIGMAS:
        sp, sq = blur(p, sigma), blur(q, sigma)
        dp = (sp[..., :, 2:] - sp[..., :, :-2]) / 2   # d/dx of the east gradient, columns
        dq = (sq[..., :-2, :] - sq[..., 2:, :]) / 2   # d/dy of the north gradient (rows run south)
        laplacian = F.pad(dp, (1, 1, 0, 0), mode="replicate") + F.pad(dq, (0, 0, 1, 1), mode="replicate")
        laplacians.append(laplacian / (1 + laplacian.abs()))
    return torch.cat(laplacians, 1)


class DetailDrawer(nn.Module):
    """shading + a correction that a small nonlinear network draws at each cell from the Lambert
    shadings, the shading so far, its edge band (finer than 2 cells) and the curvatures. Few weights
    that see only 7 cells around each: what it learns is about local forms, which other terrain has
    too. Its last convolution starts at zero, so it starts as the shading it is given.

    `pointwise`: 1 x 1 convolutions, a function of each cell's features alone (their blurs give them
    their context): a third of the cost, since onnxruntime runs 3 x 3 convolutions of few channels
    over every cell slowly."""

    def __init__(self, lights, filters, padding_mode, pointwise=False):
        super().__init__()
        layers, c_in = [], lights + 2 + len(CURVATURE_SIGMAS)
        for dilation in DRAWER_DILATIONS:
            layer = nn.Conv2d(c_in, filters, 1) if pointwise else \
                nn.Conv2d(c_in, filters, 3, padding=dilation, dilation=dilation, padding_mode=padding_mode)
            layers += [layer, nn.ReLU(inplace=True)]
            c_in = filters
        last = nn.Conv2d(filters, 1, 1)
        nn.init.zeros_(last.weight)
        nn.init.zeros_(last.bias)
        self.net = nn.Sequential(*layers, last)

    @staticmethod
    def features(shading, lights, slopes):
        """What the drawer sees, taken on the whole tile (its blurs need the cells around)."""
        edge = shading - blur(shading, max(EDGE_SIGMAS))
        return torch.cat([shading, edge, lights, curvatures(slopes)], 1)

    def forward(self, shading, features):
        return shading + self.net(features)
