"""A raster's values at grid positions (a tile's lattice cells turned onto the grid): bilinear between
cell centres, exact on them, and continued beyond the raster's edges by point reflection (Extension).
"""
import numpy as np


def sample(read, rows, cols, height, width, limits=None):
    """Values at fractional grid positions (bilinear), continued beyond the raster's edges (see
    `Extension`) within `limits`.

    `read(row, col, nrows, ncols)` returns a block of the raster; positions that fall on cell
    centres are gathered exactly, without interpolation.
    """
    rows, cols = Extension(rows, height), Extension(cols, width)
    (top, bottom), (left, right) = rows.span, cols.span
    block = read(top, left, bottom - top + 1, right - left + 1)

    def along_cols(r):   # at grid rows r (inside the raster), columns beyond the edges reflected
        return cols.combine(lambda c: _bilinear(block, r - top, c - left), limits=limits)

    return rows.combine(along_cols, limits=limits)


def _bilinear(block, rows, cols):
    r_lo, c_lo = np.floor(rows).astype(np.int64), np.floor(cols).astype(np.int64)
    if np.array_equal(r_lo, rows) and np.array_equal(c_lo, cols):
        return block[r_lo, c_lo]
    r_hi = np.minimum(r_lo + 1, block.shape[0] - 1)
    c_hi = np.minimum(c_lo + 1, block.shape[1] - 1)
    fr, fc = rows - r_lo, cols - c_lo
    upper = block[r_lo, c_lo] * (1 - fc) + block[r_lo, c_hi] * fc
    lower = block[r_hi, c_lo] * (1 - fc) + block[r_hi, c_hi] * fc
    return upper * (1 - fr) + lower * fr


def sample_axes(read, rows, cols, height, width, limits=None):
    """Values at the cells rows x cols (1-D integer vectors), continued beyond the raster's edges (see
    `Extension`) within `limits`: the unturned case, read as one block without per-cell coordinates."""
    rows, cols = Extension(rows, height), Extension(cols, width)
    (top, bottom), (left, right) = rows.span, cols.span
    block = read(top, left, bottom - top + 1, right - left + 1)
    values = rows.combine(lambda r: _taken(block, r - top, 0), axis=0, limits=limits)
    return cols.combine(lambda c: _taken(values, c - left, 1), axis=1, limits=limits)


def _taken(values, index, axis):
    """values at the integer positions `index` along `axis`: a view where they are a run of cells (a
    window inside the raster), which spares copying megabytes for every window and tile."""
    index = np.asarray(index, np.int64)
    if index.size and index[-1] - index[0] == index.size - 1 and np.all(index[1:] - index[:-1] == 1):
        return values[(slice(None),) * axis + (slice(index[0], index[-1] + 1),)]
    return np.take(values, index, axis=axis)


class Extension:
    """Positions along one axis of a raster of `size` cells, continued beyond its edges by point
    reflection: through the edge cell, the value 2 x the edge cell's minus that of the mirror image
    (and again through the far edge, for rasters smaller than a tile). A surface reflected through
    its edge keeps its slope there, a plane stays the same plane; a mirror (even reflection) would
    flatten the outermost cells, which then shade as a ring of level ground around every sheet.
    Network tiles reach far beyond a small DEM: there the continuation is held within the DEM's
    elevation range (`limits`), so that a slope at the edge runs up or down to it and no further.

    As a sum: sign x f(mirrored) + at_first x f(first cell) + at_last x f(last cell)."""

    def __init__(self, index, size):
        index = np.asarray(index)
        self.mirrored = reflect(index, size)
        self.last = size - 1
        self.beyond = (index < 0) | (index > self.last)
        if size == 1 or not self.beyond.any():
            self.sign, self.at_first, self.at_last = 1, 0, 0
            return
        period = 2 * self.last
        folds = np.floor((index + self.last) / period)   # translations by a period: +2 (f(last) - f(first))
        folded = index - folds * period                   # in [-last, last)
        self.sign = np.where(folded < 0, -1, 1)
        self.at_first = np.where(folded < 0, 2, 0) - 2 * folds
        self.at_last = 2 * folds

    @property
    def span(self):
        """First and last cell to read."""
        cells = [self.mirrored.min(), self.mirrored.max()]
        cells += [0] if np.any(self.at_first) else []
        cells += [self.last] if np.any(self.at_last) else []
        return int(np.floor(min(cells))), int(np.ceil(max(cells)))

    def combine(self, values_at, axis=None, limits=None):
        """`values_at(positions)` (values at positions inside the raster, along this axis) continued to
        every position. `axis`: where 1-D positions lie in the values' shape (None: the same shape);
        `limits`: (lowest, highest) value a continued position may take."""
        taken = values_at(self.mirrored)
        if not self.beyond.any():
            return taken
        along = (lambda a: a) if axis is None else (lambda a: np.expand_dims(a, tuple(range(axis + 1, taken.ndim))))
        continued = along(self.sign) * taken
        for weight, cell in ((self.at_first, 0), (self.at_last, self.last)):
            if np.any(weight):
                continued = continued + along(weight) * values_at(np.full_like(self.mirrored, cell))
        if limits is not None:
            continued = np.clip(continued, *limits)
        return np.where(along(self.beyond), continued, taken)


def reflect(index, size):
    """Mirror (integer or fractional) cell coordinates into [0, size - 1], as numpy's 'reflect' pad."""
    index = np.asarray(index)
    if size == 1:
        return np.zeros_like(index)
    period = 2 * (size - 1)
    index = np.mod(index, period)
    return np.where(index > size - 1, period - index, index)
