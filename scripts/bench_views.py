"""The core's bench rows for views: a 1000 x 700-cell view of the 5000 x 5000 bench DEM at the DEM's
cells, 2.5x and 5x, shaded by shade_dem in one process through one ShadingCache (as the live view
does): the first view of each zoom (the pyramid built, the tile size new to onnxruntime) and the
median of the next VIEWS, each panned elsewhere.

    python scripts/bench_views.py [--views 10] [--size 5000]
"""
import os
import statistics
import sys
import tempfile
import time

from bench import CELL, bench_dem, view_bench_options

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from relief_shading_plugin.core import ShadeOptions, ShadingCache, shade_dem, shipped_models  # noqa: E402

CANVAS = (1000, 700)   # pixels: columns, rows
ZOOMS = (1, 2.5, 5)    # the canvas's cells, in the DEM's


def view_extent(zoom, col, row):
    """The extent of the canvas centred on cell (col, row) of the bench DEM, at `zoom` times its cells."""
    x, y, cell = 500000 + col * CELL, 9950000 - row * CELL, CELL * zoom
    return (x - CANVAS[0] / 2 * cell, y - CANVAS[1] / 2 * cell, x + CANVAS[0] / 2 * cell, y + CANVAS[1] / 2 * cell)


def main():
    options = view_bench_options(__doc__.split("\n\n")[0])
    dem, model = bench_dem(options.size), shipped_models()["neural_swisstopo_smr100"]
    with tempfile.TemporaryDirectory() as folder:
        cache, out = ShadingCache(os.path.join(folder, "cache")), os.path.join(folder, "view.tif")
        for zoom in ZOOMS:
            centre = options.size / 2
            seconds = []
            for index in range(options.views + 1):   # panned by a fifth of the canvas each time
                col, row = centre + (index % 5 - 2) * CANVAS[0] / 5 * zoom, centre + (index % 3 - 1) * CANVAS[1] / 5 * zoom
                started = time.perf_counter()
                shade_dem(dem, out, model, ShadeOptions(extent=view_extent(zoom, col, row),
                                                        cell_size=None if zoom == 1 else CELL * zoom), cache=cache)
                seconds.append(time.perf_counter() - started)
            print(f"core view {CANVAS[0]} x {CANVAS[1]} cells at {zoom:g}x the DEM's cells: "
                  f"{statistics.median(seconds[1:]):.2f} s (median of {options.views}; first view {seconds[0]:.2f} s)")
    print(f"load average at the end: {' '.join(f'{load:.2f}' for load in os.getloadavg())}")


if __name__ == "__main__":
    main()
