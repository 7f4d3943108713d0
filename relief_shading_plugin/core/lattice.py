"""The tile lattice of a run, as pure geometry: which tiles a window of the grid needs, which cells
of the source those tiles read, and the tile size that computes the fewest cells.

The lattice is the grid turned by the light's rotation (rotation.Rotation), anchored at the area
shaded, and cut into the network's tiles (tiling.TileGeometry). It is one for the whole area, so any
window's cells come out the same whichever process shades them; and its tiles lie whole poolings of
the network apart, in the same phase for any area, so an extent shades as in the whole run.
"""
import math

import numpy as np

from .errors import ShadingError
from .rotation import Extension
from .tiling import SIZE_MULTIPLE, TileGeometry
from .windows import Window, cut

SAMPLING_MARGIN = 2        # lattice cells around a window for bilinear sampling
# lattice cells that the tiles of an extent reach beyond the network's border: the network draws a cell
# from the terrain within some 80 cells around it, and so from more than a tile's border of 50
EXTENT_CONTEXT = SIZE_MULTIPLE
# input cells of a tile tried when the model accepts any size; above 1280 the network's
# activations pass 1 GB
LARGE_TILES = range(768, 1280 + 1, SIZE_MULTIPLE)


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


def area_windows(rotation, tiles, area, size):
    """(window, lattice polygon, tiles it needs) for the windows of `size` cells of `area`, a Window of
    the grid."""
    planned = []
    for window in cut(area, size):
        polygon = lattice_polygon(rotation, window)
        planned.append((window, polygon, tiles_for_window(tiles, polygon)))
    return planned


def _reflected_span(low, high, size):
    """First and last cell that sampling between grid positions `low` and `high` reads (rotation's
    Extension: mirror images and the edge cells they are reflected through), a cell more on each side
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
