"""The core's bench rows for views: a 1000 x 700-cell view at the DEM's cells, 2.5x and 5x, shaded by
shade_dem in one process through one ShadingCache (as the live view does): the first view of each zoom
(the pyramid built, the tile size new to onnxruntime) and the median of the next VIEWS, each panned
elsewhere; grey, and beside it the colour relief in swiss (the live view's colour table), their views
alternated in the same pass: the colour view first at every other extent. On four DEMs: the 5000 x 5000
bench DEM (no nodata), the same terrain warped to UTM 32N (nodata in its margin), that warp with its
holes filled beforehand (no nodata: the same cells to read and resample, no hole), and the Kattegat
coast warped to UTM 32N with its sea as nodata.

    python scripts/bench_views.py [--views 10] [--size 5000]
"""
import os
import statistics
import sys
import tempfile
import time

from osgeo import gdal

from bench import OUT, SOURCE, bench_dem, view_bench_options

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from relief_shading_plugin.core import ShadeOptions, ShadingCache, shade_dem, shipped_models  # noqa: E402

gdal.UseExceptions()

CANVAS = (1000, 700)   # pixels: columns, rows
ZOOMS = (1, 2.5, 5)    # the canvas's cells, in the DEM's
KINDS = {"grey": None, "colour relief in swiss": "swiss"}   # the views compared, by shade_dem's colours
KATTEGAT = os.path.join(os.path.dirname(SOURCE), "kattegat_coast_lowland_3arcsec.tif")


def margin_dem(size):
    """The bench's terrain as `gdalwarp -ts SIZE SIZE -r cubic -t_srs EPSG:32632` makes it: cells of
    about 22 m, nodata in a margin of a cell or two along its edges (0.03 % of its cells)."""
    path = os.path.join(OUT, f"margin{size}.tif")
    if not os.path.exists(path):
        gdal.Warp(path, SOURCE, width=size, height=size, resampleAlg="cubic", dstSRS="EPSG:32632")
    return path


def filled_twin(path):
    """The DEM at `path` with its holes filled beforehand and no nodata left: the same cells, no hole."""
    twin = path.replace(".tif", "_filled.tif")
    if not os.path.exists(twin):
        dataset = gdal.Translate(twin, path)
        band = dataset.GetRasterBand(1)
        gdal.FillNodata(band, None, 100, 0)
        band.DeleteNoDataValue()
    return twin


def sea_dem():
    """The Kattegat coast as `gdalwarp -tr 20 20 -r cubic -srcnodata 0 -dstnodata -32768 -t_srs EPSG:32632`
    makes it: 3204 x 5678 cells of 20 m, its sea nodata (87 % of its cells)."""
    path = os.path.join(OUT, "sea20m.tif")
    if not os.path.exists(path):
        gdal.Warp(path, KATTEGAT, xRes=20, yRes=20, resampleAlg="cubic", srcNodata=0, dstNodata=-32768,
                  dstSRS="EPSG:32632")
    return path


def view_extent(dataset, zoom, col, row):
    """The extent of the canvas centred on cell (col, row) of `dataset`, at `zoom` times its cells."""
    x0, dx, _, y0, _, dy = dataset.GetGeoTransform()
    x, y, cell = x0 + col * dx, y0 + row * dy, dx * zoom
    return (x - CANVAS[0] / 2 * cell, y - CANVAS[1] / 2 * cell, x + CANVAS[0] / 2 * cell, y + CANVAS[1] / 2 * cell)


def bench_views(dem, model, views, folder):
    """Rows of the views of `dem` at each zoom, panned by a fifth of the canvas about its centre: each
    extent shaded grey and in colour, which goes first by turns."""
    dataset = gdal.Open(dem)
    width, height, cell = dataset.RasterXSize, dataset.RasterYSize, dataset.GetGeoTransform()[1]
    dataset = None
    cache, out = ShadingCache(os.path.join(folder, "cache")), os.path.join(folder, "view.tif")
    for zoom in ZOOMS:
        seconds = {kind: [] for kind in KINDS}
        for index in range(views + 1):
            col = width / 2 + (index % 5 - 2) * CANVAS[0] / 5 * zoom
            row = height / 2 + (index % 3 - 1) * CANVAS[1] / 5 * zoom
            options = ShadeOptions(extent=view_extent(gdal.Open(dem), zoom, col, row),
                                   cell_size=None if zoom == 1 else cell * zoom)
            for kind in list(KINDS)[::-1] if index % 2 else KINDS:
                started = time.perf_counter()
                shade_dem(dem, out, model, options, cache=cache, colours=KINDS[kind])
                seconds[kind].append(time.perf_counter() - started)
        for kind in KINDS:
            yield (f"{os.path.basename(dem)}: core view {CANVAS[0]} x {CANVAS[1]} cells at {zoom:g}x the DEM's "
                   f"cells, {kind}: {statistics.median(seconds[kind][1:]):.2f} s (median of {views}; first view "
                   f"{seconds[kind][0]:.2f} s)")


def main():
    options = view_bench_options(__doc__.split("\n\n")[0])
    model = shipped_models()["neural_swisstopo_smr100"]
    for dem in (bench_dem(options.size), margin_dem(options.size), filled_twin(margin_dem(options.size)), sea_dem()):
        with tempfile.TemporaryDirectory() as folder:
            for row in bench_views(dem, model, options.views, folder):
                print(row, flush=True)
    print(f"load average at the end: {' '.join(f'{load:.2f}' for load in os.getloadavg())}")


if __name__ == "__main__":
    main()
