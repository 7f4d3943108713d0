"""Seams and sheet edges of a shading: how much the outermost cells and the tile overlaps stand out.

    python scripts/seams.py [MODEL.onnx] [--contrast 3] [--picture PNG]

- edge ring: the mean |difference| between the outermost two rows (or columns) of a shading over
  the median of that figure between neighbouring rows (columns) inside: 1 = the outermost cells
  are shaded like every other pair of neighbours; a ring of different tone reads far above 1.
  Beside it, the same over the median of the next NEXT pairs only: terrain rougher along one
  side than inside raises the first figure, a ring raises both.
- sea seams: on the open sea of the Kattegat DEM (cells at or below 0 m, more than 60 cells from
  land) the range of the column means and of the row means, in grey levels: a tile grid shows as
  bands of another tone along the tile overlaps. --picture draws that sea at 1:1, stretched to
  +-6 grey levels around its median tone (land in white), where a grid cannot hide.
"""
import argparse
import os
import tempfile

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from osgeo import gdal
from scipy.ndimage import distance_transform_edt

from qgis_run import ROOT
from relief_shading_plugin.core import ShadeOptions, shade_dem
from relief_shading_plugin.core.model import DEFAULT_MODEL, shipped_models

gdal.UseExceptions()
DEMS = os.path.join(ROOT, "..", "shared", "data", "dems")
KATTEGAT = os.path.join(DEMS, "kattegat_coast_lowland_3arcsec.tif")
RING_DEMS = ("san_gabriel_mountains_30m", "mongon_desert_hills_30m")
OPEN_SEA = 60   # cells from land


NEXT = 5     # pairs of rows (columns) next to the outermost pair


def edge_ring(shading, against="interior"):
    """{side: outermost pair's mean |difference| over the median of the interior's pairs}, for the
    four sides; `against` "next": over the median of the NEXT pairs beside it."""
    a = shading.astype(np.float64)
    rows = np.abs(np.diff(a, axis=0)).mean(axis=1)   # one figure per pair of neighbouring rows
    cols = np.abs(np.diff(a, axis=1)).mean(axis=0)
    ring = {}
    for side, pairs in (("top", rows), ("bottom", rows[::-1]), ("left", cols), ("right", cols[::-1])):
        beside = pairs[1:-1] if against == "interior" else pairs[1:1 + NEXT]
        ring[side] = float(pairs[0] / np.median(beside))
    return ring


def open_sea(dem):
    """Cells at or below sea level (or without data) more than OPEN_SEA cells from any land cell."""
    sea = ~(dem > 0)
    return sea & (distance_transform_edt(sea) > OPEN_SEA)


def sea_seams(shading, dem):
    """(range of the column means, range of the row means) over the open sea, in grey levels."""
    sea = open_sea(dem)
    values = np.where(sea, shading.astype(np.float64), np.nan)
    columns, rows = np.nanmean(values[:, sea.any(axis=0)], axis=0), np.nanmean(values[sea.any(axis=1)], axis=1)
    return float(np.ptp(columns)), float(np.ptp(rows))


STRETCH = 6     # grey levels either side of the sea's tone in the picture
PICTURE = 600   # cells a side at most


def picture(shading, dem, path, title):
    sea = open_sea(dem)
    rows, cols = np.nonzero(sea.any(axis=1))[0], np.nonzero(sea.any(axis=0))[0]
    window = (slice(rows[0], min(rows[-1] + 1, rows[0] + PICTURE)), slice(cols[0], min(cols[-1] + 1, cols[0] + PICTURE)))
    values, inside = shading[window].astype(float), sea[window]
    tone = np.median(values[inside])
    stretched = np.where(inside, (values - tone) / (2 * STRETCH) + 0.5, 1.0)
    h, w = stretched.shape
    fig = plt.figure(figsize=(w / 100, (h + 60) / 100), dpi=100)
    ax = fig.add_axes((0, 40 / (h + 60), 1, h / (h + 60)))
    ax.imshow(stretched, cmap="gray", vmin=0, vmax=1, interpolation="nearest")
    ax.set_axis_off()
    fig.text(0.5, 1 - 10 / (h + 60), f"{title}: open sea at 1:1, {tone:.0f} +- {STRETCH} grey levels (black to white)",
             ha="center", va="center", fontsize=7)
    fig.text(0.5, 20 / (h + 60), "Elevation: SRTM3 (NASA), public domain",
             ha="center", va="center", fontsize=6)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def read(path):
    return gdal.Open(path).ReadAsArray()


def on_grid_of(dem_path, shading_path):
    """The DEM on the shading's grid (nearest cell): a geographic DEM is shaded on square cells."""
    ds = gdal.Open(shading_path)
    x0, dx, _, y0, _, dy = ds.GetGeoTransform()
    bounds = (x0, y0 + ds.RasterYSize * dy, x0 + ds.RasterXSize * dx, y0)
    warped = gdal.Warp("", dem_path, format="MEM", outputBounds=bounds, width=ds.RasterXSize, height=ds.RasterYSize,
                       dstSRS=ds.GetProjection(), resampleAlg="near", outputType=gdal.GDT_Float32, dstNodata=-32768)
    return warped.ReadAsArray()


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("model", nargs="?", default=shipped_models().get(DEFAULT_MODEL))
    p.add_argument("--contrast", type=float, default=3.0, help="the second sea run's CONTRAST")
    p.add_argument("--picture", help="PNG of the open sea at the defaults, stretched")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        for name in RING_DEMS:
            out = os.path.join(tmp, name + ".tif")
            shade_dem(os.path.join(DEMS, name + ".tif"), out, args.model)
            for against in ("interior", "next"):
                ring = edge_ring(read(out), against)
                print(f"edge ring, {name:26s} against the {against:8s} "
                      + "  ".join(f"{side} {v:.2f}" for side, v in ring.items()))
        for contrast in (None, args.contrast):
            out = os.path.join(tmp, "kattegat.tif")
            shade_dem(KATTEGAT, out, args.model, ShadeOptions(contrast=contrast))
            dem = on_grid_of(KATTEGAT, out)
            columns, rows = sea_seams(read(out), dem)
            if args.picture and contrast is None:
                picture(read(out), dem, args.picture, os.path.basename(args.model))
            print(f"open Kattegat sea, CONTRAST {contrast or 1:g}: range of column means {columns:.2f}, "
                  f"of row means {rows:.2f} grey levels")


if __name__ == "__main__":
    main()
