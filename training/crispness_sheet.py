"""The validation strip at 1:1, one cell a pixel: manual | network | gdaldem -multidirectional, from
DHM25 and from the Terrain Tiles DEM, and the yardstick's detail_energy / edge_energy of each.

    python -m training.crispness_sheet MODEL.onnx OUT.png

Each DEM is shaded through the plugin's core at CELL_SIZE=10 with every other setting at its default
(what qgis_process runs), and gdaldem -multidirectional shades the same DEM resampled (cubic) to 10 m.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from osgeo import gdal

from relief_shading_plugin.core import ShadeOptions, load_model, shade_dem
from training.config import DHM25, ROOT, TERRAIN_TILES, Config
from training.prepare import warp

gdal.UseExceptions()
YARDSTICK = os.path.join(ROOT, "..", "shared", "eval", "interlaken_metrics.py")
STRIP = (2635000.0, 1170000.0, 2637000.0, 1175000.0)   # the yardstick's strip, EPSG:2056
CELL = 10.0


def on_strip(path, srs_wkt):
    values, _ = warp(path, STRIP, CELL, srs_wkt, "average")
    if gdal.Open(path).GetRasterBand(1).DataType == gdal.GDT_Byte:
        values = values / 255.0
    return np.nan_to_num(values, nan=0.0)


def energies(path):
    done = subprocess.run([sys.executable, YARDSTICK, path, "--json"], capture_output=True, text=True, check=True)
    f = json.loads(done.stdout)["shading"]
    return f"detail {f['detail_energy']:.2f}, edge {f['edge_energy']:.2f}"


def panels(model, tmp):
    """[(row title, [(panel title, image)])] for both DEMs."""
    srs_wkt = gdal.Open(DHM25).GetProjection()
    manual = on_strip(Config().relief, srs_wkt)
    rows = []
    for label, dem in (("DHM25", DHM25), ("Terrain Tiles", TERRAIN_TILES)):
        neural = os.path.join(tmp, "neural.tif")
        shade_dem(dem, neural, model, ShadeOptions(cell_size=CELL))
        resampled = os.path.join(tmp, "dem_10m.tif")
        gdal.Warp(resampled, dem, xRes=CELL, yRes=CELL, resampleAlg="cubic")
        hillshade = os.path.join(tmp, "multidir.tif")
        subprocess.run(["gdaldem", "hillshade", "-q", "-compute_edges", "-multidirectional", resampled, hillshade],
                       check=True)
        rows.append((label, [("manual relief (swisstopo)", manual),
                             (f"{label}: network\n{energies(neural)}", on_strip(neural, srs_wkt)),
                             (f"{label}: gdaldem -multidirectional\n{energies(hillshade)}", on_strip(hillshade, srs_wkt))]))
    return rows


def draw(rows, path, title, attribution):
    h, w = rows[0][1][0][1].shape
    gap, head, foot = 8, 30, 36
    width, height = 3 * w + 4 * gap, len(rows) * (h + head) + head + foot
    dpi = 100
    fig = plt.figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    fig.text(0.5, 1 - 12 / height, title, ha="center", va="center", fontsize=9)
    for r, (label, images) in enumerate(rows):
        top = head + r * (h + head) + head
        for c, (name, image) in enumerate(images):
            left = gap + c * (w + gap)
            ax = fig.add_axes((left / width, 1 - (top + h) / height, w / width, h / height))
            ax.imshow(image, cmap="gray", vmin=0, vmax=1, interpolation="nearest")   # one cell, one pixel
            ax.set_axis_off()
            fig.text((left + w / 2) / width, 1 - (top - 12) / height, name,
                     ha="center", va="center", fontsize=6.5)
    fig.text(0.5, foot / 2 / height, attribution, ha="center", va="center", fontsize=6, wrap=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("model")
    p.add_argument("out")
    args = p.parse_args(argv)
    info = load_model(args.model).info
    with tempfile.TemporaryDirectory() as tmp:
        rows = panels(args.model, tmp)
    draw(rows, args.out, f"{info.name}: the validation strip E 2 635 000 - 2 637 000 at 1:1 (10 m cells)",
         info.attribution)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
