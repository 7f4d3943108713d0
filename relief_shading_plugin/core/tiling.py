"""The tiles of a run: their geometry (TileGeometry: sizes, border, step, blending ramps) and the run's
lattice of them, as pure geometry (which tiles a window of the grid needs, which cells of the source
those tiles read, the tile size that computes the fewest cells, the blending width in whole poolings).

A model reads an input tile of `input_size` cells and shades only its centre, the output tile,
`border` cells in from each side (the paper's 256 -> 156 with a border of 50). Output tiles lie on the
run's lattice: tile k covers cells [k * step, k * step + output_size) with step = output_size - blend,
so neighbours overlap by `blend` cells. In the overlap, linear ramps that add up to exactly 1
cross-fade the two tiles.

The lattice is the grid turned by the light's rotation (rotation.Rotation), anchored at the area
shaded. It is one for the whole area, so any window's cells come out the same whichever process
shades them; and its tiles lie whole poolings of the network apart, in the same phase for any area,
so an extent shades as in the whole run.
"""
import math
from dataclasses import dataclass

import numpy as np

from .errors import ShadingError
from .parameters import named, parameter_named
from .sampling import Extension
from .windows import Window, cut

SIZE_MULTIPLE = 32   # five 2x poolings
SAMPLING_MARGIN = 2  # lattice cells around a window for bilinear sampling
# lattice cells that the tiles of an extent reach beyond the network's border: the network draws a cell
# from the terrain within some 80 cells around it, and so from more than a tile's border of 50
EXTENT_CONTEXT = SIZE_MULTIPLE
# input cells of a tile tried when the model accepts any size; above 1280 the network's
# activations pass 1 GB
LARGE_TILES = range(768, 1280 + 1, SIZE_MULTIPLE)


@dataclass(frozen=True)
class TileGeometry:
    input_size: int
    output_size: int
    blend: int = parameter_named("blend").default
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


def computed_cells(tiles, polygon):
    """Cells the network computes to cover a lattice polygon: its tiles, input-sized."""
    return len(tiles_for_window(tiles, polygon)) * tiles.cells


def pooling_blend(info, blend):
    """The blending width from `blend` (BLEND) at which neighbouring tiles lie a whole number of the
    network's poolings (SIZE_MULTIPLE cells) apart: every tile then pools every cell of the terrain in
    the same phase, so a cell shades alike in whichever tiles it falls (in other phases the network
    draws it up to 20 grey levels otherwise), and an extent shaded alone comes out as in the whole run.
    Tiles are multiples of SIZE_MULTIPLE, so the step between them, input - 2 border - blend, is one
    where 2 border + blend is: rounded up, or down where up is more than half the model's output tile."""
    TileGeometry(info.tiles.input_size, info.tiles.output_size, blend)   # BLEND itself fits the tiles
    border, most = info.tiles.border, info.tiles.output_size // 2
    up = blend + (-(2 * border + blend)) % SIZE_MULTIPLE
    return up if up <= most else up - SIZE_MULTIPLE


def choose_tiles(info, options, rotation, area, fitted=False):
    """Tile geometry: the model's own or the user's; where the model accepts any size, by default
    the large tile that computes the fewest cells for the whole area shaded (a Window of the grid;
    so never per window): square, or for an extent (`fitted`) of the rows and columns that fit it
    best. The blending width is BLEND's, rounded up by pooling_blend."""
    native = TileGeometry(info.tiles.input_size, info.tiles.output_size, pooling_blend(info, options.blend))
    if options.tile_size not in (None, native.input_size) and not info.dynamic_size:
        raise ShadingError(f"The model only accepts {native.input_size}-cell tiles, not {options.tile_size}.")
    if not info.dynamic_size:
        return native
    if options.tile_size and (options.tile_size % SIZE_MULTIPLE or options.tile_size < native.input_size):
        raise ShadingError(f"The tile size {options.tile_size} must be a multiple of {SIZE_MULTIPLE} and at least "
                           f"the model's {native.input_size}.")
    candidates = [options.tile_size] if options.tile_size else LARGE_TILES
    shaded = lattice_polygon(rotation, area)
    if fitted and not options.tile_size:
        corners = lattice_polygon(rotation, area, margin=0)
        rows, cols = (_sizes(native, candidates, math.ceil(corners[:, i].max()) - math.floor(corners[:, i].min()) + 1,
                             rotation) for i in (0, 1))
        geometries = [native.resized(size, across) for size in rows for across in cols]
    else:
        geometries = [native.resized(size) for size in _sizes(native, candidates, rotation.extent, rotation)]
    return min(geometries, key=lambda tiles: computed_cells(tiles, shaded))


def _sizes(native, candidates, span, rotation):
    """The candidate input sizes, none larger than a lattice span of `span` cells needs (so a small
    raster is one tile), none smaller than the model's."""
    enough = span + rotation.shift + 2 * (native.border + rotation.margin)
    enough = -(-enough // SIZE_MULTIPLE) * SIZE_MULTIPLE
    return sorted({max(native.input_size, min(size, enough)) for size in candidates})


def lattice_polygon(rotation, window, margin=SAMPLING_MARGIN):
    """Corners, on the lattice, of a window grown by `margin` cells (room for bilinear sampling)."""
    rows = [window.row - margin, window.row - margin, window.row + window.height - 1 + margin,
            window.row + window.height - 1 + margin]
    cols = [window.col - margin, window.col + window.width - 1 + margin,
            window.col + window.width - 1 + margin, window.col - margin]
    u, v = rotation.to_lattice(np.array(rows, float), np.array(cols, float))
    return np.stack([u, v], axis=1)


def _clip(polygon, axis, limit, keep_above):
    """Sutherland-Hodgman: the part of a convex polygon on one side of a line axis = limit."""
    inside = (polygon[:, axis] >= limit) if keep_above else (polygon[:, axis] <= limit)
    kept = []
    for i in range(len(polygon)):
        a, b = polygon[i], polygon[(i + 1) % len(polygon)]
        if inside[i]:
            kept.append(a)
        if inside[i] != inside[(i + 1) % len(polygon)]:
            t = (limit - a[axis]) / (b[axis] - a[axis])
            kept.append(a + t * (b - a))
    return np.array(kept).reshape(-1, 2)


def tiles_for_window(tiles, polygon):
    """Lattice tiles (ty, tx) whose output cells meet the polygon."""
    needed = []
    u_lo, u_hi = math.floor(polygon[:, 0].min()), math.floor(polygon[:, 0].max()) + 1
    for ty in tiles.tiles_covering(u_lo, u_hi + 1):
        band = _clip(_clip(polygon, 0, ty * tiles.step, True), 0, ty * tiles.step + tiles.output_size - 1, False)
        if len(band):
            v_lo, v_hi = math.floor(band[:, 1].min()), math.floor(band[:, 1].max()) + 1
            needed.extend((ty, tx) for tx in tiles.across.tiles_covering(v_lo, v_hi + 1))
    return needed


def output_cells(rotation, tiles, tile, area):
    """The cells of `area` (a Window of the grid) around those whose shading reads the output of lattice
    tile (ty, tx), as a Window (bilinear sampling reads a lattice cell beyond each side, and a cell more
    is kept for rounding); None where no cell of `area` reads it."""
    u, v = ([k * axis.step - 1, k * axis.step + axis.output_size] for k, axis in zip(tile, (tiles, tiles.across)))
    rows, cols = rotation.to_grid(*np.meshgrid(np.array(u, float), np.array(v, float), indexing="ij"))
    top, left = max(area.row, math.floor(rows.min()) - 1), max(area.col, math.floor(cols.min()) - 1)
    bottom = min(area.row + area.height, math.ceil(rows.max()) + 2)
    right = min(area.col + area.width, math.ceil(cols.max()) + 2)
    return Window(top, left, bottom - top, right - left) if top < bottom and left < right else None


def area_windows(rotation, tiles, area, size):
    """(window, lattice polygon, tiles it needs) for the windows of `size` cells of `area`, a Window of
    the grid."""
    planned = []
    for window in cut(area, size):
        polygon = lattice_polygon(rotation, window)
        planned.append((window, polygon, tiles_for_window(tiles, polygon)))
    return planned


def _reflected_span(low, high, size):
    """First and last cell that sampling between grid positions `low` and `high` reads
    (sampling.Extension: mirror images and the edge cells they are reflected through), a cell more on each side
    so that rounding never leaves one out."""
    return Extension(np.arange(math.floor(low) - 1, math.ceil(high) + 2), size).span


def read_region(rotation, tiles, height, width, needed):
    """The cells of a height x width source (a Window) that shading the lattice tiles `needed` reads."""
    spans = []
    for ty, tx in needed:
        corners = [np.array([k * axis.step - axis.border, k * axis.step - axis.border + axis.input_size - 1], float)
                   for k, axis in ((ty, tiles), (tx, tiles.across))]
        rows, cols = rotation.to_grid(*np.meshgrid(*corners, indexing="ij"))
        spans.append(_reflected_span(rows.min(), rows.max(), height) + _reflected_span(cols.min(), cols.max(), width))
    top, bottom = min(s[0] for s in spans), max(s[1] for s in spans)
    left, right = min(s[2] for s in spans), max(s[3] for s in spans)
    return Window(top, left, bottom - top + 1, right - left + 1)
