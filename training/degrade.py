"""DEMs as soft as the ones users have (SRTM, Copernicus, EU-DEM), made from a crisp one.

A network that only sees crisp DEMs learns to pass its input's softness on; shown the same manual
relief from a softened DEM, it learns to draw crisp crests from soft input (the cure of blind
super-resolution). `soften` makes a random softening of one training tile; training/prepare.py's
`softened_copy` the fixed one the figures are read at.
"""
from dataclasses import dataclass

import numpy as np
from scipy import ndimage


@dataclass(frozen=True)
class Softening:
    """The random softening of a tile, as drawn from a Softening range (metres, cells of the tile)."""
    rate: float = 0.5                # share of a source's tiles softened; the rest stay crisp
    coarsest_m: tuple = (25, 120)    # the cell the DEM is area-averaged to, uniform in this range
    blur_cells: tuple = (0.0, 1.5)   # then a Gaussian of this sigma, half of the time
    noise_m: tuple = (0.0, 0.5)      # and noise of this standard deviation
    rounded_rate: float = 0.3        # share rounded to whole metres, as SRTM is


def area_average(z, block, phase):
    """z averaged over square blocks of `block` cells whose lattice starts `phase` cells before the
    tile, and the blocks' centres in the tile's cell coordinates (rows, then columns)."""
    h, w = z.shape
    rows, cols = (-(-(n + phase) // block) * block for n in (h, w))
    padded = np.pad(z, ((phase, rows - h - phase), (phase, cols - w - phase)), mode="reflect")
    coarse = padded.reshape(rows // block, block, cols // block, block).mean(axis=(1, 3))
    centres = lambda n: np.arange(n // block) * block + (block - 1) / 2 - phase
    return coarse, centres(rows), centres(cols)


def resample_back(coarse, row_centres, col_centres, shape, order):
    """The coarse grid interpolated (order 3: cubic, 1: bilinear) back onto the tile's cells."""
    step = row_centres[1] - row_centres[0]
    r = (np.arange(shape[0]) - row_centres[0]) / step
    c = (np.arange(shape[1]) - col_centres[0]) / step
    return ndimage.map_coordinates(coarse, np.meshgrid(r, c, indexing="ij"), order=order, mode="nearest")


def soften(z, rng, cell_size, softening):
    """A randomly softened copy of the elevations `z` (metres, on cells of `cell_size` m), or `z` itself
    for the share of tiles left crisp."""
    if rng.random() >= softening.rate:
        return z
    block = max(2, round(rng.uniform(*softening.coarsest_m) / cell_size))
    coarse, rows, cols = area_average(z, block, int(rng.integers(block)))
    soft = resample_back(coarse, rows, cols, z.shape, order=3 if rng.random() < 0.5 else 1)
    if rng.random() < 0.5:
        soft = ndimage.gaussian_filter(soft, rng.uniform(*softening.blur_cells), mode="nearest")
    soft = soft + rng.normal(0.0, rng.uniform(*softening.noise_m), soft.shape)
    if rng.random() < softening.rounded_rate:
        soft = np.round(soft)
    return soft.astype(z.dtype)
