"""Light direction by rotation, as in the paper: rotate the DEM, shade, rotate back.

The model is rotated onto a "lattice": the DEM turned counter-clockwise by `angle` degrees about
a cell centre of the grid, so light from azimuth A falls from the model's training azimuth A0
when angle = A - A0. Quarter turns map cells onto cells, and are applied without interpolation.
The lattice is shifted by whole cells so that the turned raster starts `margin` cells in.
"""
import math

import numpy as np

from .tiling import reflect


class Rotation:
    def __init__(self, angle, grid_height, grid_width, margin=0):
        self.angle = angle % 360.0
        radians = math.radians(self.angle)
        cos, sin = math.cos(radians), math.sin(radians)
        if self.angle % 90 == 0:   # exact quarter turns, so cells land on cells
            cos, sin = round(cos), round(sin)
        self.cos, self.sin = cos, sin
        self.centre = (grid_height // 2, grid_width // 2)
        self.offset = (0, 0)
        u, v = self.to_lattice([0, 0, grid_height - 1, grid_height - 1], [0, grid_width - 1, 0, grid_width - 1])
        self.offset = (margin - math.floor(u.min()), margin - math.floor(v.min()))
        self.extent = max(math.ceil(u.max()) - math.floor(u.min()), math.ceil(v.max()) - math.floor(v.min())) + 1

    @property
    def identity(self):
        return self.angle == 0

    def to_grid(self, u, v):
        """Grid (row, col) of lattice (u, v)."""
        r0, c0 = self.centre
        du, dv = np.asarray(u) - self.offset[0] - r0, np.asarray(v) - self.offset[1] - c0
        return r0 + self.cos * du + self.sin * dv, c0 - self.sin * du + self.cos * dv

    def to_lattice(self, row, col):
        """Lattice (u, v) of grid (row, col)."""
        r0, c0 = self.centre
        dr, dc = np.asarray(row) - r0, np.asarray(col) - c0
        return (r0 + self.offset[0] + self.cos * dr - self.sin * dc,
                c0 + self.offset[1] + self.sin * dr + self.cos * dc)


def sample(read, rows, cols, height, width):
    """Values at fractional grid positions (bilinear), mirrored at the raster's edges.

    `read(row, col, nrows, ncols)` returns a block of the raster; positions that fall on cell
    centres are gathered exactly, without interpolation.
    """
    rows, cols = reflect(rows, height), reflect(cols, width)
    r_lo, c_lo = np.floor(rows).astype(np.int64), np.floor(cols).astype(np.int64)
    top, left = int(r_lo.min()), int(c_lo.min())
    exact = np.array_equal(r_lo, rows) and np.array_equal(c_lo, cols)
    bottom = int(r_lo.max()) + (0 if exact else 1)
    right = int(c_lo.max()) + (0 if exact else 1)
    block = read(top, left, min(bottom, height - 1) - top + 1, min(right, width - 1) - left + 1)
    r_lo, c_lo = r_lo - top, c_lo - left
    if exact:
        return block[r_lo, c_lo]
    r_hi = np.minimum(r_lo + 1, block.shape[0] - 1)
    c_hi = np.minimum(c_lo + 1, block.shape[1] - 1)
    fr, fc = rows - top - r_lo, cols - left - c_lo
    upper = block[r_lo, c_lo] * (1 - fc) + block[r_lo, c_hi] * fc
    lower = block[r_hi, c_lo] * (1 - fc) + block[r_hi, c_hi] * fc
    return upper * (1 - fr) + lower * fr


def sample_axes(read, rows, cols, height, width):
    """Values at the cells rows x cols (1-D integer vectors), mirrored at the raster's edges: the
    unturned case, read as one block without per-cell coordinates."""
    rows, cols = reflect(rows, height), reflect(cols, width)
    top, left = int(rows.min()), int(cols.min())
    block = read(top, left, int(rows.max()) - top + 1, int(cols.max()) - left + 1)
    return block[np.ix_(rows - top, cols - left)]
