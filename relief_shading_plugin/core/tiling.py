"""Tiles of a fully convolutional network, their blending, and mirrored cell coordinates.

A model reads an input tile of `input_size` cells and shades only its centre, the output
tile, `border` cells in from each side (the paper's 256 -> 156 with a border of 50). Output
tiles lie on the run's lattice: tile k covers cells [k * step, k * step + output_size) with
step = output_size - blend, so neighbours overlap by `blend` cells. In the overlap, linear
ramps that add up to exactly 1 cross-fade the two tiles. Because the lattice is the run's, a
cell's value never depends on which window asked for it.
"""
from dataclasses import dataclass

import numpy as np

from .errors import ShadingError
from .parameters import named

SIZE_MULTIPLE = 32   # five 2x poolings


@dataclass(frozen=True)
class TileGeometry:
    input_size: int
    output_size: int
    blend: int = 20
    # input cells across (columns) of a tile fitted to an extent, where they differ from input_size (its
    # rows); 0: square. A 1000 x 700 view fits 1216 x 928 cells, a quarter fewer than 1216 x 1216.
    input_cols: int = 0

    def __post_init__(self):
        for size in (self.input_size, self.input_cols):
            if size % SIZE_MULTIPLE:
                raise ShadingError(f"The input tile size {size} is not a multiple of {SIZE_MULTIPLE}.")
        if (self.input_size - self.output_size) % 2 or self.output_size <= 0 or self.output_size > self.input_size:
            raise ShadingError(f"The output tile ({self.output_size}) must be the centre of the input tile "
                               f"({self.input_size}), with the same border on every side.")
        if not 0 <= self.blend <= self.output_size // 2:
            raise ShadingError(f"{named('blend')} ({self.blend}) must be between 0 and half the output tile "
                               f"({self.output_size // 2} cells).")

    @property
    def border(self):
        return (self.input_size - self.output_size) // 2

    @property
    def step(self):
        return self.output_size - self.blend

    @property
    def across(self):
        """The tiles' geometry along the columns: this one, for square tiles."""
        if self.input_cols in (0, self.input_size):
            return self
        return TileGeometry(self.input_cols, self.input_cols - 2 * self.border, self.blend)

    @property
    def cells(self):
        """Input cells of a tile: what the network computes for it."""
        return self.input_size * self.across.input_size

    @property
    def shape(self):
        """"rows x columns" of the input tile, or its side where square, for the log."""
        return f"{self.input_size}" if self.across is self else f"{self.input_size} x {self.input_cols}"

    def crop(self, array):
        """The central output crop of an input-sized array (last two axes)."""
        b = self.border
        return array[..., b:b + self.output_size, b:b + self.output_size]

    def resized(self, input_size, input_cols=0):
        """The same border and blend on a larger input tile (large-window inference); `input_cols`: as
        many columns, where they differ."""
        return TileGeometry(input_size, input_size - 2 * self.border, self.blend, input_cols)

    def tiles_covering(self, start, stop):
        """Indices k of the lattice tiles that touch cells [start, stop) along one axis."""
        first = (start - self.output_size) // self.step + 1
        last = (stop - 1) // self.step
        return range(first, last + 1)

    def ramp(self):
        """Weights along one axis of an output tile: linear ramps of `blend` cells at both ends.

        Tile k's falling ramp and tile k+1's rising ramp cover the same cells and add up to 1.
        """
        weights = np.ones(self.output_size, dtype=np.float32)
        if self.blend:
            rising = (np.arange(self.blend, dtype=np.float32) + 0.5) / self.blend
            weights[:self.blend] = rising
            weights[-self.blend:] = 1.0 - rising
        return weights


def reflect(index, size):
    """Mirror (integer or fractional) cell coordinates into [0, size - 1], as numpy's 'reflect' pad."""
    index = np.asarray(index)
    if size == 1:
        return np.zeros_like(index)
    period = 2 * (size - 1)
    index = np.mod(index, period)
    return np.where(index > size - 1, period - index, index)
