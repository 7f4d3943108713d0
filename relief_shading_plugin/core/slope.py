"""Horn's (1981) slope kernels and Lambert's law: one definition for the analytic Lambert model,
the network's fixed slope features (training, torch) and the lowland detail of the tone controls."""
import math

import numpy as np

HORN_EAST = np.array([[-1, 0, 1], [-2, 0, 2], [-1, 0, 1]], np.float32) / 8
HORN_NORTH = np.array([[1, 2, 1], [0, 0, 0], [-1, -2, -1]], np.float32) / 8


def horn_gradients(z, cell_m):
    """East and north gradients (rise over run) of the cells inside a 1-cell halo of `z`: the kernels
    above, each a difference along one axis smoothed by 1 2 1 along the other (a few passes over z)."""
    scale = 1 / (8 * cell_m)

    def smoothed(difference, axis):   # 1 2 1 along `axis`, without the 1-cell halo
        ahead, middle, behind = (difference[(slice(None),) * axis + (slice(i, difference.shape[axis] - 2 + i),)]
                                 for i in range(3))
        total = ahead + behind
        total += middle
        total += middle
        total *= scale
        return total
    return smoothed(z[:, 2:] - z[:, :-2], 0), smoothed(z[:-2] - z[2:], 1)


def lambert(p, q, azimuth, altitude=45.0):
    """n . l for the surface normal (-p, -q, 1) (p east, q north gradients) and a light from
    `azimuth` degrees clockwise from north; numpy arrays or torch tensors alike."""
    a, h = math.radians(azimuth), math.radians(altitude)
    lx, ly, lz = math.sin(a) * math.cos(h), math.cos(a) * math.cos(h), math.sin(h)
    return (-lx * p - ly * q + lz) / (1 + p * p + q * q) ** 0.5
