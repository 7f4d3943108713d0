"""The one output file: a Cloud-Optimized GeoTIFF made of the parts that one process or the workers of
a cluster shaded, moved to OUTPUT only when complete.

No step decodes and encodes the whole output on one host. The shaded parts are tiled GeoTIFFs on the
output's tiles (TILE cells, DEFLATE with the horizontal predictor, as the core writes them), so their
compressed tiles are the COG's full resolution as they are. The overviews are made by squares of
SQUARE cells, on the workers where there are workers: each square reads its cells and writes its own
tiles of the first SQUARE_LEVELS overviews, and hands back the sums behind its smallest one; the
few cells of the smaller overviews follow from those sums. Then tiff.write_cog copies every tile's
bytes into the COG's layout. An overview cell is the mean of the cells with data under it (rounded,
nodata 0 where there are none), the same whichever square or worker made it.

The grey shading has one band, grey levels with 0 for no data; the colour relief four, red, green, blue
and alpha, pixel-interleaved in each tile as GDAL's COG driver writes RGBA, the alpha band saying where
there is data (its transparent cells are 0 in every band, as the core writes them). Its overview cells
are the means of the colours under them with data, so that a cell at the edge of no data keeps its
colour, not darkened by transparent black.
"""
import os
from concurrent.futures import ThreadPoolExecutor
from xml.sax.saxutils import escape

import numpy as np
from osgeo import gdal

from relief_shading_plugin.core import Window, check_free_space, cut

from .tiff import STRUCTURE, read_ifds, tile_spans, write_cog

TILE = 256              # cells a side of the COG's tiles: those of the core's GeoTIFF
SQUARE_LEVELS = 4       # overviews a square makes (at most 4: its sums are of 16 bits)
SQUARE = TILE << SQUARE_LEVELS   # so that each overview of a square starts on a tile
THREADS = 8             # squares made at once in one process (a square holds up to 170 MB, 250 MB in RGBA)
LARGEST_OVERVIEW = 512  # overviews halve the raster until it fits in this many cells a side
PART_OPTIONS = ["TILED=YES", f"BLOCKXSIZE={TILE}", f"BLOCKYSIZE={TILE}", "COMPRESS=DEFLATE", "ZLEVEL=1",
                "PREDICTOR=2", "BIGTIFF=IF_SAFER"]
RGBA = 4
RGBA_OPTIONS = ["PHOTOMETRIC=RGB", "ALPHA=YES"]   # ExtraSamples: unassociated alpha
SOURCE = ('<SimpleSource><SourceFilename relativeToVRT="0">{path}</SourceFilename><SourceBand>{band}</SourceBand>'
          '<SrcRect xOff="0" yOff="0" xSize="{width}" ySize="{height}"/>'
          '<DstRect xOff="{col}" yOff="{row}" xSize="{width}" ySize="{height}"/></SimpleSource>')
COMPRESSION, PREDICTOR, DEFLATE, HORIZONTAL = 259, 317, 8, 2
# the samples (bits, photometric, count, planar configuration, extra samples, format), compression, nodata
OVERVIEW_TAGS = {258, COMPRESSION, 262, 277, 284, PREDICTOR, 338, 339, 42113}


def overview_count(height, width):
    count = 0
    while max(height, width) > LARGEST_OVERVIEW:
        height, width, count = -(-height // 2), -(-width // 2), count + 1
    return count


def _meets(a, b):
    return a.row < b.row + b.height and b.row < a.row + a.height and a.col < b.col + b.width and b.col < a.col + a.width


def _holds(part, row, col, height, width):
    return part.row <= row and part.col <= col and row + height <= part.row + part.height and \
        col + width <= part.col + part.width


def _copyable(part, row, col, height, width):
    """Whether the tile at (row, col) is one of the part's own tiles."""
    return _holds(part, row, col, height, width) and (row - part.row) % TILE == 0 and (col - part.col) % TILE == 0


def _tiles(height, width):
    return [(row, col, min(TILE, height - row), min(TILE, width - col))
            for row in range(0, height, TILE) for col in range(0, width, TILE)]


def squares(height, width, parts):
    """The overview squares of a height x width output shaded in `parts`, [(Window of its cells, file)]:
    [(square, the parts it reads, whether it also makes its full-resolution tiles)]. A square makes them
    where a tile is not a part's own (a part that does not start on the tiles, or no part: no data)."""
    planned = []
    for square in cut(Window(0, 0, height, width), SQUARE):
        meeting = [(part, path) for part, path in parts if _meets(part, square)]
        whole = any(not any(_copyable(part, square.row + r, square.col + c, h, w) for part, _ in meeting)
                    for r, c, h, w in _tiles(square.height, square.width))
        planned.append((square, meeting, whole))
    return planned


def _halve(sums, counts, kind):
    """The sums (bands, rows, cols) and counts (rows, cols) of cells with data under each cell of the next
    overview, in numbers of `kind`."""
    rows, cols = counts.shape
    halved = []
    for a in (sums, counts):
        if rows % 2 or cols % 2:
            a = np.pad(a, [(0, 0)] * (a.ndim - 2) + [(0, rows % 2), (0, cols % 2)])
        halved.append(a[..., 0::2, 0::2].astype(kind) + a[..., 1::2, 0::2] + a[..., 0::2, 1::2] + a[..., 1::2, 1::2])
    return halved


def _means(sums, counts):
    """Rounded means of the cells with data (half up, in whole numbers), 0 where none has data; a band
    at a time, so that a square of RGBA holds little more than one of grey."""
    counts = counts.astype(np.int64)
    data, twice = counts > 0, np.maximum(2 * counts, 1)
    return np.stack([np.where(data, (2 * band.astype(np.int64) + counts) // twice, 0).astype(np.uint8)
                     for band in sums])


def _write_part(path, values):
    """A part of (bands, rows, cols) bytes: grey, or RGBA."""
    bands, rows, cols = values.shape
    part = gdal.GetDriverByName("GTiff").Create(path, cols, rows, bands, gdal.GDT_Byte,
                                                PART_OPTIONS + (RGBA_OPTIONS if bands == RGBA else []))
    part.WriteRaster(0, 0, cols, rows, np.ascontiguousarray(values), band_list=list(range(1, bands + 1)))
    part = None
    return path


def make_square(square, parts, whole, overviews, folder, bands=1):
    """Read the square's cells from its parts (of `bands` bands) and write its tiles of the first overviews
    (and of the full resolution where `whole`) into `folder`. Returns {"files": {level: file}, "sums",
    "counts"}: the sums and counts under its smallest overview, where smaller overviews follow."""
    values = np.zeros((bands, square.height, square.width), np.uint8)
    for part, path in parts:
        top, left = max(part.row, square.row), max(part.col, square.col)
        bottom = min(part.row + part.height, square.row + square.height)
        right = min(part.col + part.width, square.col + square.width)
        values[:, top - square.row:bottom - square.row, left - square.col:right - square.col] = \
            gdal.Open(path).ReadAsArray(left - part.col, top - part.row, right - left, bottom - top)
    name = os.path.join(folder, f"square_{square.row}_{square.col}_level_{{}}.tif")
    files = {0: _write_part(name.format(0), values)} if whole else {}
    # data where the last band is not 0: the grey, or alpha. 16 bits hold the sums under a cell of the
    # fourth overview (255 x 256) and their counts
    sums, counts = values, values[-1] > 0
    for level in range(1, min(SQUARE_LEVELS, overviews) + 1):
        sums, counts = _halve(sums, counts, np.uint16)
        files[level] = _write_part(name.format(level), _means(sums, counts))
    smaller = overviews > SQUARE_LEVELS
    return {"files": files, "sums": sums if smaller else None, "counts": counts if smaller else None}


def _smaller_overviews(made, height, width, overviews, folder):
    """{level: file} of the overviews beyond the squares', from their sums."""
    if overviews <= SQUARE_LEVELS:
        return {}
    shape = (-(-height >> SQUARE_LEVELS), -(-width >> SQUARE_LEVELS))
    bands = len(made[0][1]["sums"])
    sums, counts = np.zeros((bands, *shape), np.int64), np.zeros(shape, np.int64)
    for square, result in made:
        top, left = square.row >> SQUARE_LEVELS, square.col >> SQUARE_LEVELS
        rows, cols = result["counts"].shape
        sums[:, top:top + rows, left:left + cols] = result["sums"]
        counts[top:top + rows, left:left + cols] = result["counts"]
    files = {}
    for level in range(SQUARE_LEVELS + 1, overviews + 1):
        sums, counts = _halve(sums, counts, np.int64)
        files[level] = _write_part(os.path.join(folder, f"overview_{level}.tif"), _means(sums, counts))
    return files


class _Spans(dict):
    """The tiles of each part file, read once, checked to be the COG's own."""

    def __missing__(self, path):
        tags = read_ifds(path)[0]
        offsets, counts, size = tile_spans(path)
        if size != (TILE, TILE) or tags[COMPRESSION][2][:2] != bytes([DEFLATE, 0]) or \
                tags.get(PREDICTOR, (0, 0, b"\1\0"))[2][:2] != bytes([HORIZONTAL, 0]):
            raise RuntimeError(f"{path} is not tiled and compressed as the Cloud-Optimized GeoTIFF is "
                               f"({TILE}-cell tiles, DEFLATE with the horizontal predictor)")
        self[path] = offsets, counts
        return self[path]


def _level_tiles(level, height, width, parts, made, smaller, spans):
    """The (file, offset, byte count) of each tile of a level, row by row."""
    height, width = -(-height >> level), -(-width >> level)
    files = {square: result["files"] for square, result in made}
    tiles = []
    for row, col, rows, cols in _tiles(height, width):
        if level in smaller:
            path, (top, left, across) = smaller[level], (row, col, -(-width // TILE))
        else:
            full = row << level, col << level
            square = next(s for s in files if _holds(s, *full, 1, 1))
            owner = level == 0 and next((p for p in parts if _copyable(p[0], row, col, rows, cols)), None)
            if owner:
                (part, path), origin = owner, (owner[0].row, owner[0].col, owner[0].width)
            else:
                path, origin = files[square][level], (square.row >> level, square.col >> level,
                                                      -(-square.width >> level))
            top, left, across = row - origin[0], col - origin[1], -(-origin[2] // TILE)
        offsets, counts = spans[path]
        index = top // TILE * across + left // TILE
        tiles.append((path, int(offsets[index]), int(counts[index])))
    return width, height, tiles


def _describe_bands(dataset, source):
    """Each band of `dataset` as that of `source` is: its nodata (the grey's), colour and description."""
    for index in range(1, source.RasterCount + 1):
        band, theirs = dataset.GetRasterBand(index), source.GetRasterBand(index)
        if theirs.GetNoDataValue() is not None:
            band.SetNoDataValue(theirs.GetNoDataValue())
        band.SetColorInterpretation(theirs.GetColorInterpretation())
        band.SetDescription(theirs.GetDescription())


def _template(reference, height, width, path):
    """The tags of the COG besides its structure, from a GeoTIFF without tiles that GDAL writes with the
    georeference, metadata and bands of `reference` (the shading or colour relief, or the VRT of its blocks)."""
    source = gdal.Open(reference)
    bands = source.RasterCount
    template = gdal.GetDriverByName("GTiff").Create(path, width, height, bands, gdal.GDT_Byte, PART_OPTIONS +
                                                    (RGBA_OPTIONS if bands == RGBA else []) + ["SPARSE_OK=TRUE"])
    template.SetGeoTransform(source.GetGeoTransform())
    if source.GetProjection():
        template.SetProjection(source.GetProjection())
    template.SetMetadata(source.GetMetadata())
    _describe_bands(template, source)
    template = None
    tags = {tag: value for tag, value in read_ifds(path)[0].items() if tag not in STRUCTURE}
    return tags, {tag: value for tag, value in tags.items() if tag in OVERVIEW_TAGS}


def assemble(reference, parts, made, output, folder, progress):
    """Put the COG together in `folder` from the parts [(Window of the output's cells, file)] and the
    squares made [(square, make_square's result)], then move it to `output` (the same folder as OUTPUT's
    run folder, so the move is atomic)."""
    source = gdal.Open(reference)
    height, width = source.RasterYSize, source.RasterXSize
    source = None
    overviews = overview_count(height, width)
    smaller = _smaller_overviews(made, height, width, overviews, folder)
    main_tags, overview_tags = _template(reference, height, width, os.path.join(folder, "template.tif"))
    spans = _Spans()
    levels = [_level_tiles(level, height, width, parts, made, smaller, spans) for level in range(overviews + 1)]
    check_free_space(folder, sum(count + 8 for _, _, tiles in levels for _, _, count in tiles),
                     "the Cloud-Optimized GeoTIFF")
    partial = os.path.join(folder, "cog.tif")
    write_cog(partial, main_tags, overview_tags, levels, TILE, progress)
    os.replace(partial, output)


def write_here(shading, output, folder, progress):
    """The COG of a shading made in this process, its squares made on this computer's cores."""
    source = gdal.Open(shading)
    parts = [(Window(0, 0, source.RasterYSize, source.RasterXSize), shading)]
    planned, overviews = squares(source.RasterYSize, source.RasterXSize, parts), \
        overview_count(source.RasterYSize, source.RasterXSize)
    bands, source = source.RasterCount, None
    with ThreadPoolExecutor(min(os.cpu_count() or 1, THREADS)) as pool:
        made = list(pool.map(lambda plan: (plan[0], make_square(*plan, overviews, folder, bands)), planned))
    assemble(shading, parts, made, output, folder, progress)


def mosaic(plan, blocks, path, metadata=None):
    """A VRT at `path` of the plan's area from its shaded blocks, [(block, GeoTIFF)] (Windows of the
    grid), each at its cells (whole cell offsets, never worked out again from coordinates); the bands as
    the blocks have them, the plan's metadata and `metadata` (the colour relief's)."""
    first = gdal.Open(blocks[0][1])
    grid = plan.area_grid(plan.area)
    vrt = gdal.GetDriverByName("VRT").Create(path, grid.width, grid.height, 0)
    vrt.SetGeoTransform(grid.geotransform)
    if plan.projection:
        vrt.SetProjection(plan.projection)
    vrt.SetMetadata({**plan.metadata, **(metadata or {})})
    for number in range(1, first.RasterCount + 1):
        vrt.AddBand(first.GetRasterBand(number).DataType)
        for index, (block, file) in enumerate(blocks):
            vrt.GetRasterBand(number).SetMetadataItem(
                f"source_{index}", SOURCE.format(path=escape(file), band=number, width=block.width,
                                                 height=block.height, col=block.col - plan.area.col,
                                                 row=block.row - plan.area.row), "new_vrt_sources")
    _describe_bands(vrt, first)
    vrt.FlushCache()
    return path
