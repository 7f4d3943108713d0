"""Light direction by rotation, as in the paper: rotate the DEM, shade, rotate back.

The model is rotated onto a "lattice": the DEM turned counter-clockwise by `angle` degrees about
a cell centre of the grid, so light from azimuth A falls from the model's training azimuth A0
when angle = A - A0. Quarter turns map cells onto cells, and are applied without interpolation.
The lattice is shifted by whole cells so that the turned area (the raster, or the part of it that
is shaded) starts `margin` cells in: the lattice is anchored at the area, so that a small area is
covered by as few tiles as its size needs, wherever it lies on the raster. The DEM's values at the
turned positions are sampling.py's.
"""
import math

import numpy as np

from .tiling import SIZE_MULTIPLE


class Rotation:
    def __init__(self, angle, grid_height, grid_width, margin=0, area=None):
        """`area` (a windows.Window): the cells that are shaded, by default the whole grid. The
        turn is about the grid's centre wherever the area lies, so that lattice cells fall on the same
        points of the terrain (and sample it alike) for any area, and the lattice moves with the area by
        whole poolings of the network (SIZE_MULTIPLE cells), so that tiles pool the terrain alike."""
        self.angle = angle % 360.0
        radians = math.radians(self.angle)
        cos, sin = math.cos(radians), math.sin(radians)
        if self.angle % 90 == 0:   # exact quarter turns, so cells land on cells
            cos, sin = round(cos), round(sin)
        self.cos, self.sin, self.margin = cos, sin, margin
        self.centre = (grid_height // 2, grid_width // 2)
        cells = (0, 0, grid_height, grid_width) if area is None else (area.row, area.col, area.height, area.width)
        whole, needed = self._anchor((0, 0, grid_height, grid_width), margin), self._anchor(cells, margin)
        # the whole grid's offset, moved by whole poolings at least as far as the area needs
        self.offset = tuple(w + SIZE_MULTIPLE * math.ceil((n - w) / SIZE_MULTIPLE) for w, n in zip(whole, needed))
        self.shift = max(o - n for o, n in zip(self.offset, needed))   # cells of that alignment, beyond the margin
        u, v = self.to_lattice(*self._corners(cells))
        self.extent = max(math.ceil(u.max()) - math.floor(u.min()), math.ceil(v.max()) - math.floor(v.min())) + 1

    @staticmethod
    def _corners(cells):
        top, left, height, width = cells
        bottom, right = top + height - 1, left + width - 1
        return np.array([top, top, bottom, bottom], float), np.array([left, right, left, right], float)

    def _anchor(self, cells, margin):
        """The offset at which the cells (top, left, height, width) start `margin` lattice cells in."""
        u, v = self._turned(*self._corners(cells))
        return margin - math.floor(u.min()), margin - math.floor(v.min())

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
        u, v = self._turned(row, col)
        return u + self.offset[0], v + self.offset[1]

    def _turned(self, row, col):
        r0, c0 = self.centre
        dr, dc = np.asarray(row) - r0, np.asarray(col) - c0
        return r0 + self.cos * dr - self.sin * dc, c0 + self.sin * dr + self.cos * dc
