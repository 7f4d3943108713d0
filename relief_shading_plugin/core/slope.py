"""Horn's (1981) slope kernels and Lambert's law: one definition for the analytic Lambert model,
the network's fixed slope features (training, torch) and the lowland detail of the tone controls."""
import math

import numpy as np

HORN_EAST = np.array([[-1, 0, 1], [-2, 0, 2], [-1, 0, 1]], np.float32) / 8
HORN_NORTH = np.array([[1, 2, 1], [0, 0, 0], [-1, -2, -1]], np.float32) / 8


def horn_gradients(z, cell_m):
    """East and north gradients (rise over run) of the cells inside a 1-cell halo of `z`."""
    def correlate(kernel):
        return sum(kernel[i, j] * z[i:z.shape[0] - 2 + i, j:z.shape[1] - 2 + j]
                   for i in range(3) for j in range(3) if kernel[i, j])
    return correlate(HORN_EAST) / cell_m, correlate(HORN_NORTH) / cell_m


def lambert(p, q, azimuth, altitude=45.0):
    """n . l for the surface normal (-p, -q, 1) (p east, q north gradients) and a light from
    `azimuth` degrees clockwise from north; numpy arrays or torch tensors alike."""
    a, h = math.radians(azimuth), math.radians(altitude)
    lx, ly, lz = math.sin(a) * math.cos(h), math.cos(a) * math.cos(h), math.sin(h)
    return (-lx * p - ly * q + lz) / (1 + p * p + q * q) ** 0.5
