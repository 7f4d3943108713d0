"""The DEM's holes (nodata) filled, so that coastlines and gaps do not shade as cliffs. GDAL's fill
interpolates into a hole from the data at most FILL_DISTANCE cells away along rows and columns, so a
window filled alone gives its cells the values that filling the whole raster gives them, as long as it
reaches FILL_DISTANCE cells beyond them.

A run copies the region its tiles read and fills the copy (raster_io.PlannedElevations). The views of
a ShadingCache copy it alike but fill less, and once (KeptFill): only the blocks of the grid that hold
a hole where the view reads, each filled once and kept for the views after on the same grid, so that
a view that reads no hole fills nothing; and a block with no data within FILL_DISTANCE of it (open
sea), which the fill would leave as it is, is taken as it is."""
import itertools

import numpy as np
from osgeo import gdal

from .dem_checks import reading

FILL_DISTANCE = 256   # cells: at least the context a tile sees beyond its output
FILLED = "the DEM's copy with its holes filled"
BLOCK = 64            # cells of the grid a side of a block filled and kept
REACH = FILL_DISTANCE // BLOCK   # blocks around a block where the data its fill reads lie (a whole number)
KEPT_CELLS = 4096 * 4096   # a region of more cells is filled as a run fills it: its blocks are not kept
MANY_WINDOWS = 16     # windows of blocks to fill, at most, before one window around them all
IN_MEMORY = ["TEMP_FILE_DRIVER=MEM"]   # GDAL's work files of the fill: the same values, and no file


def values_and_valid(band, row, col, rows, cols):
    """The elevations of a block of `band`, and which of them hold data (its mask, and finite)."""
    values = band.ReadAsArray(col, row, cols, rows).astype(np.float64)
    valid = band.GetMaskBand().ReadAsArray(col, row, cols, rows) > 0
    return values, valid & np.isfinite(values)


def fill_holes(band, options=()):
    """Interpolate into the holes of `band` (its mask's), in place, from data at most FILL_DISTANCE away."""
    gdal.FillNodata(band, None, FILL_DISTANCE, 0, options=list(options))


def filled_bytes(rows, cols):
    """The most that the DEM's copy with its holes filled, of rows x cols cells, takes on disk: 32 bits
    a cell, in whole tiles of GDAL's 256 cells a side."""
    return 4 * (-(-rows // 256) * 256) * (-(-cols // 256) * 256)


def filled_region(region, height, width):
    """(top, left, bottom, right) of the cells that filling the holes around `region` (a Window of a
    height x width grid) copies: GDAL's fill looks at most FILL_DISTANCE cells away."""
    return _grown(region.row, region.col, region.row + region.height, region.col + region.width, height, width)


def _grown(top, left, bottom, right, height, width):
    """The cells (top, left, bottom, right) and FILL_DISTANCE beyond, within a height x width grid."""
    return (max(0, top - FILL_DISTANCE), max(0, left - FILL_DISTANCE),
            min(height, bottom + FILL_DISTANCE), min(width, right + FILL_DISTANCE))


def source_identity(dataset, band_index):
    """What the cells of band `band_index` of `dataset` (the DEM, or its VRT resampled onto a grid,
    whose text names its source and its cells) are made of, besides the DEM's version."""
    return band_index, dataset.RasterYSize, dataset.RasterXSize, (dataset.GetMetadata("xml:VRT") or [None])[0]


def _rectangles(blocks):
    """The blocks (row, col) as few rectangles (top, left, bottom, right, in blocks, the ends past them):
    the runs along each row of blocks, each merged with the same run in the rows below."""
    rectangles, reaching = [], {}   # (left, right) -> top, of the rectangles that reach the row above
    rows = [row for row, _ in blocks]
    for row in range(min(rows, default=0), max(rows, default=-1) + 2):
        cols = {col for r, col in blocks if r == row}
        spans = {(col, next(end for end in range(col, col + len(cols) + 1) if end not in cols))
                 for col in cols if col - 1 not in cols}
        rectangles += [(top, left, row, right) for (left, right), top in reaching.items() if (left, right) not in spans]
        reaching = {span: reaching.get(span, row) for span in spans}
    return rectangles


def _spread(holding, reach):
    """Where a True of `holding` lies within `reach` places along both axes (a square around each)."""
    for axis in (0, 1):
        total = np.pad(holding, [(reach + 1, reach) if a == axis else (0, 0) for a in (0, 1)]).cumsum(axis)
        ends = total.shape[axis]
        holding = np.take(total, range(2 * reach + 1, ends), axis) - np.take(total, range(ends - 2 * reach - 1), axis) > 0
    return holding


def _cells_of(windows):
    return sum((bottom - top) * (right - left) for top, left, bottom, right, _ in windows)


def _around(windows):
    """The window (top, left, bottom, right, blocks) around `windows`, with all their blocks."""
    return (min(window[0] for window in windows), min(window[1] for window in windows),
            max(window[2] for window in windows), max(window[3] for window in windows),
            [block for window in windows for block in window[4]])


def _merged(windows):
    """The windows (top, left, bottom, right, blocks) merged, two into the one around both wherever that
    has no more cells than the two, so that the cells of a hole that both reach are filled once; one
    window around all of them where they are more than MANY_WINDOWS (holes strewn all over)."""
    windows = list(windows)
    if len(windows) > MANY_WINDOWS:
        return [_around(windows)]
    for first, second in itertools.combinations(range(len(windows)), 2):
        around = _around([windows[first], windows[second]])
        if _cells_of([around]) <= _cells_of([windows[first], windows[second]]):
            return _merged([window for index, window in enumerate(windows) if index not in (first, second)] + [around])
    return windows


def _overlap(cells, row, col, rows, cols):
    """Where the cells (top, left, bottom, right) meet the block (row, col, rows, cols) of a read, which
    they overlap: as slices of the read and of the cells."""
    top, left = max(cells[0], row), max(cells[1], col)
    bottom, right = min(cells[2], row + rows), min(cells[3], col + cols)
    return ((np.s_[top - row:bottom - row], np.s_[left - col:right - col]),
            (np.s_[top - cells[0]:bottom - cells[0]], np.s_[left - cells[1]:right - cells[1]]))


def _any_per_block(cells):
    """Whether any of the cells (from the corner of a block on) is True, per block of BLOCK x BLOCK cells."""
    padded = np.zeros((-(-cells.shape[0] // BLOCK) * BLOCK, -(-cells.shape[1] // BLOCK) * BLOCK), bool)
    padded[:cells.shape[0], :cells.shape[1]] = cells
    return padded.reshape(padded.shape[0] // BLOCK, BLOCK, -1, BLOCK).any(axis=(1, 3))


class _DataMap:
    """Which blocks of the grid hold data (a cell that the mask leaves), from block `origin` (row, col)
    on: what a block's fill reads lies in the blocks with data within REACH of it."""

    def __init__(self, top, left, data):
        self.origin, self.data = (top, left), data
        self._near = _spread(data, REACH)

    def near(self, block):
        """Whether data lie within REACH of `block`: else GDAL's fill leaves it as it is."""
        return self._near[block[0] - self.origin[0], block[1] - self.origin[1]]

    def within(self, top, left, bottom, right):
        """The blocks with data of a rectangle of blocks (the ends past it), cut at the grid's first ones."""
        (row, col) = self.origin
        return self.data[max(0, top - row):max(0, bottom - row), max(0, left - col):max(0, right - col)]

    def exact(self, window):
        """The blocks of `window` ((top, left, bottom, right) cells, on blocks) whose fill reads no data
        beyond it: filled in the window, they have the values of the whole raster's fill."""
        first = (window[0] // BLOCK, window[1] // BLOCK)
        rows = np.s_[first[0] - self.origin[0]:-(-window[2] // BLOCK) - self.origin[0]]
        cols = np.s_[first[1] - self.origin[1]:-(-window[3] // BLOCK) - self.origin[1]]
        beyond = self.data.copy()
        beyond[rows, cols] = False
        return {(first[0] + row, first[1] + col) for row, col in zip(*np.nonzero(~_spread(beyond, REACH)[rows, cols]))}


class KeptFill:
    """The band of one grid (`dataset`'s band `band_index`: the DEM, or its VRT on the grid) as a view
    reads it: the cells of `copy` (raster_io's copy of the region read, holes not filled, read in the
    grid's cells), the holes of `region` (a Window) filled in blocks of BLOCK cells as the view first
    reads them, each once for all views of the grid. `kept` (a ShadingCache's KeptFills) gives the
    blocks that an earlier view filled and keeps those filled here."""

    def __init__(self, dataset, band_index, dem, region, copy, kept):
        self.dataset, self.band_index, self.dem, self.copy, self.kept = dataset, band_index, dem, copy, kept
        self.height, self.width = dataset.RasterYSize, dataset.RasterXSize
        self.blocks = {}   # (block row, block col) -> (values, valid) of its cells, holes filled
        self._holed = set(self._holding(region))

    def _holding(self, region):
        """The blocks that hold a hole of `region` (a Window): a cell of the copy's mask that is 0."""
        window = (region.row, region.col, region.height, region.width)
        holes = self.copy.GetMaskBand().ReadAsArray(region.col, region.row, region.width, region.height) == 0
        return [block for block in self._blocks(*window) if holes[_overlap(self._cells(block), *window)[0]].any()]

    def _blocks(self, row, col, rows, cols):
        return [(r, c) for r in range(row // BLOCK, (row + rows - 1) // BLOCK + 1)
                for c in range(col // BLOCK, (col + cols - 1) // BLOCK + 1)]

    def _cells(self, block):
        """(top, left, bottom, right) of the grid's cells of `block`."""
        row, col = block[0] * BLOCK, block[1] * BLOCK
        return row, col, min(self.height, row + BLOCK), min(self.width, col + BLOCK)

    def _fill(self, blocks):
        """The blocks filled, or taken from those kept. One view of the grid fills at a time, so that the
        next takes what it filled."""
        if not blocks:
            return
        with self.kept.lock:
            found = self.kept.get(blocks)
            missing = [block for block in blocks if block not in found]
            new = self._filled_anew(missing) if missing else {}
        self.blocks.update(found)
        self.blocks.update((block, new[block]) for block in missing)

    def _filled_anew(self, blocks):
        """{block: (values, valid)} of `blocks` and of the blocks that their fills fill alike, kept."""
        data = self._data_around(blocks)
        new = {block: self._as_copied(block) for block in blocks if not data.near(block)}
        claimed = set(blocks)   # each block filled by one window: its own, or the first that fills it alike
        for window in _merged(self._window(rectangle, data) for rectangle in
                              _rectangles([block for block in blocks if block not in new])):
            spare = data.exact(window) - claimed
            claimed |= spare
            new.update(self._filled((*window, spare)))
        self.kept.keep(new)
        return new

    def _data_around(self, blocks):
        """The _DataMap of the blocks around `blocks`, as far as their fills read and a block of those
        fills reaches."""
        top, left = (max(0, min(block[i] for block in blocks) - 2 * REACH) for i in (0, 1))
        bottom, right = (max(block[i] for block in blocks) + 2 * REACH + 1 for i in (0, 1))
        rows, cols = min(self.height, bottom * BLOCK) - top * BLOCK, min(self.width, right * BLOCK) - left * BLOCK
        with reading(self.dem, *self.dem.under(self.height, self.width, top * BLOCK, left * BLOCK, rows, cols)):
            mask = self.dataset.GetRasterBand(self.band_index).GetMaskBand().ReadAsArray(
                left * BLOCK, top * BLOCK, cols, rows)   # a NaN where the mask has none counts as data: filled
        return _DataMap(top, left, _any_per_block(mask > 0))

    def _as_copied(self, block):
        """(values, valid) of a block as the copy holds it: the fill of a block without data within reach."""
        top, left, bottom, right = self._cells(block)
        values, valid = self.copy.read(top, left, bottom - top, right - left)
        return values.astype(np.float32), valid

    def _window(self, rectangle, data):
        """(top, left, bottom, right, blocks) of the cells that filling the blocks of `rectangle` (in
        blocks) copies: theirs and those of the blocks with data within REACH of them (a fill reads no
        other cell: the rest of the FILL_DISTANCE around them would be filled in vain)."""
        top, left, bottom, right = rectangle
        first_row, first_col = max(0, top - REACH), max(0, left - REACH)
        rows, cols = np.nonzero(data.within(first_row, first_col, bottom + REACH, right + REACH))
        if rows.size:
            top, bottom = min(top, first_row + int(rows.min())), max(bottom, first_row + int(rows.max()) + 1)
            left, right = min(left, first_col + int(cols.min())), max(right, first_col + int(cols.max()) + 1)
        return (top * BLOCK, left * BLOCK, min(self.height, bottom * BLOCK), min(self.width, right * BLOCK),
                [(row, col) for row in range(rectangle[0], rectangle[2]) for col in range(rectangle[1], rectangle[3])])

    def _filled(self, window):
        """{block: (values, valid)} of the blocks of `window` (_window's, and spare blocks of it whose fill
        reads no data beyond it), filled in a copy of its cells in memory: those asked for, and the spare
        ones that hold a hole and are not kept yet, which a view after will not fill again."""
        top, left, bottom, right, blocks, spare = window
        with reading(self.dem, *self.dem.under(self.height, self.width, top, left, bottom - top, right - left)):
            copy = gdal.Translate("", self.dataset, format="MEM", bandList=[self.band_index],
                                  outputType=gdal.GDT_Float32, srcWin=[left, top, right - left, bottom - top])
            band = copy.GetRasterBand(1)
            holed = _any_per_block(band.GetMaskBand().ReadAsArray() == 0)
            fill_holes(band, IN_MEMORY)
            values, valid = values_and_valid(band, 0, 0, bottom - top, right - left)
        spare = [block for block in spare if holed[block[0] - top // BLOCK, block[1] - left // BLOCK]]
        kept = self.kept.get(spare)
        filled = {}
        for block in set(blocks) | {block for block in spare if block not in kept}:
            first_row, first_col, end_row, end_col = self._cells(block)
            cells = np.s_[first_row - top:end_row - top, first_col - left:end_col - left]
            filled[block] = values[cells].astype(np.float32), valid[cells]
        return filled

    def read(self, row, col, rows, cols):
        """(values, valid) of a block of the region's cells, its holes filled where data lie near them."""
        self._fill([block for block in self._blocks(row, col, rows, cols) if block in self._holed
                    and block not in self.blocks])
        values, valid = self.copy.read(row, col, rows, cols)
        for block in self._blocks(row, col, rows, cols):
            if block in self.blocks:
                read, cells = _overlap(self._cells(block), row, col, rows, cols)
                holes = ~valid[read]
                values[read][holes] = self.blocks[block][0][cells][holes]
                valid[read][holes] = self.blocks[block][1][cells][holes]
        return values, valid
