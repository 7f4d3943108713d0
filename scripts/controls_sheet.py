"""Pictures of the cartographer's controls on real DEMs, for the README.

    python scripts/controls_sheet.py [OUT_FOLDER]     (default: docs)

controls.png: each tone control beside the network's own shading, on every DEM of
../shared/data/dems and the Interlaken Terrain Tiles DEM; water.png: the Interlaken lakes and the
Kattegat sea from polygons of their flats (water_polygons), without and with WATER; preview.png: a
preview EXTENT beside the whole run; scale.png: one DEM at three MAP_SCALEs.
"""
import argparse
import os
import sys
import tempfile

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from osgeo import gdal  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from relief_shading_plugin.core import ShadeOptions, shade_dem  # noqa: E402
from relief_shading_plugin.core.model import load_model, model_for_map_scale, shipped_models  # noqa: E402
from scripts.water_polygons import INTERLAKEN_LAKES, KATTEGAT_SEA, water_polygons  # noqa: E402

gdal.UseExceptions()
SHARED = os.path.join(ROOT, "..", "shared", "data")
DEMS = sorted(os.path.join(SHARED, "dems", name) for name in os.listdir(os.path.join(SHARED, "dems"))
              if name.endswith(".tif") and "tiny" not in name) + [os.path.join(SHARED, "interlaken",
                                                                               "dem_terraintiles_25m.tif")]
CONTROLS = (("the network's own", {}), ("AERIAL_PERSPECTIVE 0.6", {"aerial_perspective": 0.6}),
            ("CONTRAST 1.5", {"contrast": 1.5}), ("BRIGHTNESS 0.4", {"brightness": 0.4}),
            ("FLAT_DETAIL 1", {"flat_detail": 1.0}))


def shaded(dem, folder, name, model=None, **options):
    path = os.path.join(folder, name + ".tif")
    shade_dem(dem, path, model or shipped_models()["neural_swisstopo_smr100"], ShadeOptions(**options))
    return np.ma.masked_equal(gdal.Open(path).ReadAsArray(), 0)


def save(fig, out):
    """The figure with the attribution its data asks for (the network's training data; the DEMs')."""
    attribution = load_model(shipped_models()["neural_swisstopo_smr100"]).info.attribution
    fig.text(0.5, 0.003, f"Network trained on data: {attribution}. DEMs: SRTM, USGS, ASTER GDEM; Interlaken: "
             "Terrain Tiles (as above), see ../shared/data/README.md", ha="center", va="bottom", fontsize=6.5,
             wrap=True)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    fig.savefig(out, dpi=110)
    plt.close(fig)


def show(ax, image, title):
    ax.imshow(image, cmap="gray", vmin=1, vmax=255, interpolation="lanczos")
    ax.set_title(title, fontsize=8)
    ax.set_axis_off()


def controls(out, folder):
    fig, axes = plt.subplots(len(DEMS), len(CONTROLS), figsize=(2.6 * len(CONTROLS), 2.5 * len(DEMS)))
    for row, dem in enumerate(DEMS):
        for column, (title, options) in enumerate(CONTROLS):
            image = shaded(dem, folder, f"{row}_{column}", **options)
            show(axes[row, column], image, (os.path.basename(dem)[:-4] + "\n" if column == 0 else "") + title)
    save(fig, out)


def water(out, folder):
    cases = ((os.path.join(SHARED, "interlaken", "dem_terraintiles_25m.tif"), INTERLAKEN_LAKES),
             (os.path.join(SHARED, "dems", "kattegat_coast_lowland_3arcsec.tif"), KATTEGAT_SEA))
    fig, axes = plt.subplots(len(cases), 3, figsize=(11, 3.8 * len(cases)))
    for row, (dem, rule) in enumerate(cases):
        polygons = water_polygons(dem, os.path.join(folder, f"water{row}.gpkg"), **rule)
        name = os.path.basename(dem)[:-4]
        show(axes[row, 0], shaded(dem, folder, f"w{row}a"), f"{name}\nthe network's own")
        show(axes[row, 1], shaded(dem, folder, f"w{row}b", water=polygons), "WATER: one even tone")
        show(axes[row, 2], shaded(dem, folder, f"w{row}c", water=polygons, water_nodata=True),
             "WATER as no data (transparent)")
    save(fig, out)


def preview(out, folder):
    dem = os.path.join(SHARED, "dems", "san_gabriel_mountains_30m.tif")
    x0, cell, _, y0, _, _ = gdal.Open(dem).GetGeoTransform()
    col, row, size = 420, 150, 300
    extent = (x0 + col * cell, y0 - (row + size) * cell, x0 + (col + size) * cell, y0 - row * cell)
    whole, part = shaded(dem, folder, "whole"), shaded(dem, folder, "preview", extent=extent)
    difference = np.abs(part.astype(int) - whole[row:row + size, col:col + size].astype(int))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6), gridspec_kw={"width_ratios": [2.3, 1, 1]})
    show(axes[0], whole, "the whole DEM (red: the preview's EXTENT)")
    axes[0].add_patch(plt.Rectangle((col - 0.5, row - 0.5), size, size, fill=False, color="red", linewidth=1.5))
    show(axes[1], part, f"EXTENT: {size} x {size} cells")
    axes[2].imshow(difference, cmap="magma", vmin=0, vmax=5, interpolation="nearest")
    axes[2].set_title(f"difference: at most {difference.max()}, on average {difference.mean():.2f} grey levels\n"
                      "(black 0, white 5)", fontsize=8)
    axes[2].set_axis_off()
    save(fig, out)


def scale(out, folder):
    """As the plugin does with MODEL left out: the network follows from the scale too."""
    dem = os.path.join(SHARED, "dems", "mount_st_helens_volcano_30m.tif")
    scales = (250000, 500000, 1000000)
    fig, axes = plt.subplots(1, len(scales), figsize=(4 * len(scales), 5))
    for ax, denominator in zip(axes, scales):
        model = model_for_map_scale(shipped_models(), denominator)
        show(ax, shaded(dem, folder, f"s{denominator}", model, map_scale=denominator),
             f"MAP_SCALE {denominator:,}\n{os.path.basename(model)[:-5]}")
    save(fig, out)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("out", nargs="?", default=os.path.join(ROOT, "docs"))
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as folder:
        controls(os.path.join(args.out, "controls.png"), folder)
        water(os.path.join(args.out, "water.png"), folder)
        preview(os.path.join(args.out, "preview.png"), folder)
        scale(os.path.join(args.out, "scale.png"), folder)


if __name__ == "__main__":
    main()
