"""The validation strip at 1:1, one cell a pixel: manual | network | gdaldem -multidirectional, from
DHM25, DHM25 softened to 50 m and to 100 m, and the Terrain Tiles DEM, with the yardstick's
detail_energy / edge_energy of each; and those energies against the DEM's softness.

    python -m training.crispness_sheet MODEL.onnx OUT.png [--energy ENERGY.png]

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
from training.prepare import softened_copy, warp

gdal.UseExceptions()
YARDSTICK = os.path.join(ROOT, "..", "shared", "eval", "interlaken_metrics.py")
STRIP = (2635000.0, 1170000.0, 2637000.0, 1175000.0)   # the yardstick's strip, EPSG:2056
CELL = 10.0
SOFTENED = (50, 100)   # metres: DHM25 area-averaged to these cells, then resampled back to 25 m


def on_strip(path, srs_wkt):
    values, _ = warp(path, STRIP, CELL, srs_wkt, "average")
    if gdal.Open(path).GetRasterBand(1).DataType == gdal.GDT_Byte:
        values = values / 255.0
    return np.nan_to_num(values, nan=0.0)


def yardstick(path):
    done = subprocess.run([sys.executable, YARDSTICK, path, "--json"], capture_output=True, text=True, check=True)
    return json.loads(done.stdout)["shading"]


def yardstick_dems(tmp):
    """{label: path} of the DEMs the strip is shaded from, crisp to soft: DHM25, DHM25 softened (a stand-in
    for the SRTM / Copernicus DEMs users have), the Terrain Tiles DEM."""
    return {"DHM25": DHM25,
            **{f"DHM25 softened to {m} m": softened_copy(DHM25, m, os.path.join(tmp, f"dhm25_{m}m.tif"))
               for m in SOFTENED},
            "Terrain Tiles": TERRAIN_TILES}


def shadings(model, dem, tmp):
    """The network's shading of `dem` (core, CELL_SIZE=10, other settings at their defaults) and gdaldem
    -multidirectional of the DEM resampled (cubic) to 10 m: {"neural": path, "gdaldem-multidir": path}."""
    stem = os.path.join(tmp, os.path.splitext(os.path.basename(dem))[0])
    shade_dem(dem, stem + "_neural.tif", model, ShadeOptions(cell_size=CELL))
    gdal.Warp(stem + "_10m.tif", dem, xRes=CELL, yRes=CELL, resampleAlg="cubic")
    subprocess.run(["gdaldem", "hillshade", "-q", "-compute_edges", "-multidirectional", stem + "_10m.tif",
                    stem + "_multidir.tif"], check=True)
    return {"neural": stem + "_neural.tif", "gdaldem-multidir": stem + "_multidir.tif"}


def panels(model, tmp):
    """[(row title, [(panel title, image)])] for each DEM, and {label: {"neural": figures, ...}}."""
    srs_wkt = gdal.Open(DHM25).GetProjection()
    manual = on_strip(Config().relief, srs_wkt)
    rows, figures = [], {}
    for label, dem in yardstick_dems(tmp).items():
        paths = shadings(model, dem, tmp)
        figures[label] = {kind: yardstick(path) for kind, path in paths.items()}
        energy = lambda kind: f"detail {figures[label][kind]['detail_energy']:.2f}, edge {figures[label][kind]['edge_energy']:.2f}"
        rows.append((label, [("manual relief (swisstopo)", manual),
                             (f"{label}\nnetwork: {energy('neural')}", on_strip(paths["neural"], srs_wkt)),
                             (f"{label}\ngdaldem -multidirectional: {energy('gdaldem-multidir')}",
                              on_strip(paths["gdaldem-multidir"], srs_wkt))]))
    return rows, figures


def draw_energies(figures, path, title, attribution):
    """Detail and edge energy of the network and the hillshade against the DEM's softness; the manual
    relief is 1 by definition."""
    labels = list(figures)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), sharey=True)
    for ax, key, name in zip(axes, ("detail_energy", "edge_energy"), ("detail energy (10 - 80 m)", "edge energy (5 - 20 m)")):
        for kind, style in (("neural", "o-"), ("gdaldem-multidir", "s--")):
            ax.plot(labels, [figures[label][kind][key] for label in labels], style,
                    label="network" if kind == "neural" else "gdaldem -multidirectional")
        ax.axhline(1.0, color="k", lw=0.8, label="manual relief")
        ax.set_title(name, fontsize=9)
        ax.tick_params(axis="x", labelsize=7, rotation=15)
    axes[0].set_ylabel("share of the manual relief's contrast")
    axes[0].legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.text(0.5, 0.01, attribution, ha="center", fontsize=6)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    fig.savefig(path, dpi=100)
    plt.close(fig)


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
    p.add_argument("--energy", help="PNG of the energies against the DEM's softness")
    args = p.parse_args(argv)
    info = load_model(args.model).info
    with tempfile.TemporaryDirectory() as tmp:
        rows, figures = panels(args.model, tmp)
    draw(rows, args.out, f"{info.name}: the validation strip E 2 635 000 - 2 637 000 at 1:1 (10 m cells)",
         info.attribution)
    print(f"wrote {args.out}")
    if args.energy:
        draw_energies(figures, args.energy, f"{info.name}: contrast carried, by the DEM's softness (validation strip)",
                      info.attribution)
        print(f"wrote {args.energy}")


if __name__ == "__main__":
    main()
