"""Pictures of the colour relief (neuralhillshade:colour), for the README and docs/colour.md.

    python scripts/colour_sheet.py [OUT_FOLDER]     (default: docs)

colour_interlaken.png: swisstopo's hand-drawn grey relief of Interlaken beside the network's colour relief
in the swiss table from DHM25, on the area both cover, 10 m cells at 1:1; colour_san_gabriel.png: the San
Gabriel Mountains (SRTM, 30 m) in swiss and hypsometric, at half resolution; colour_tables.png: each
shipped table as its chart of grey (across) and relative elevation (up). Each picture carries the
attribution of its data.
"""
import argparse
import os
import sys
import tempfile

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import font_manager  # noqa: E402
from osgeo import gdal  # noqa: E402
from PIL import Image, ImageDraw, ImageFont  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from relief_shading_plugin.core import ShadeOptions, colour_dem, load_colour_table, shipped_colour_tables  # noqa: E402
from relief_shading_plugin.core.model import load_model, shipped_models  # noqa: E402

gdal.UseExceptions()
SHARED = os.path.join(ROOT, "..", "shared", "data")
DHM25 = os.path.join(ROOT, "training", "data", "dem_dhm25_25m.tif")
MANUAL = os.path.join(SHARED, "interlaken", "relief_smr100_5m.tif")
SAN_GABRIEL = os.path.join(SHARED, "dems", "san_gabriel_mountains_30m.tif")
BOTH = (2628750, 1170000, 2637000, 1175000)   # the area that DHM25 and the manual relief both cover, LV95
SWISSTOPO = "Source: Federal Office of Topography swisstopo"
FONT = ImageFont.truetype(font_manager.findfont("DejaVu Sans"), 15)
SMALL = ImageFont.truetype(font_manager.findfont("DejaVu Sans"), 11)
GAP, TITLE, FOOT = 8, 26, 30   # pixels between panels, above them and below


def network_attribution():
    return load_model(shipped_models()["neural_swisstopo_smr100"]).info.attribution


def coloured(dem, folder, colours, **options):
    """The colour relief of `dem` in `colours`, as (rows, cols, 4) bytes."""
    path = os.path.join(folder, f"{os.path.basename(dem)}.{colours}.tif")
    colour_dem(dem, path, colours, shipped_models()["neural_swisstopo_smr100"], ShadeOptions(**options))
    return np.moveaxis(gdal.Open(path).ReadAsArray(), 0, -1)


def sheet(panels, titles, footer, out):
    """Panels (RGB or grey arrays of one height) side by side at 1:1, each under its title, the footer
    (the attribution) below; saved with an adaptive palette, so that the picture stays small."""
    height = max(panel.shape[0] for panel in panels)
    width = sum(panel.shape[1] for panel in panels) + GAP * (len(panels) - 1)
    picture = Image.new("RGB", (width, TITLE + height + FOOT), "white")
    draw, left = ImageDraw.Draw(picture), 0
    for panel, title in zip(panels, titles):
        image = Image.fromarray(panel).convert("RGBA")
        background = Image.new("RGBA", image.size, "white")
        picture.paste(Image.alpha_composite(background, image).convert("RGB"), (left, TITLE))
        draw.text((left + 4, 4), title, fill="black", font=FONT)
        left += panel.shape[1] + GAP
    for line, text in enumerate(footer):
        draw.text((4, TITLE + height + 3 + 13 * line), text, fill="black", font=SMALL)
    picture.quantize(256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).save(out, optimize=True)
    print(f"wrote {out} ({os.path.getsize(out) // 1000} KB)")


def interlaken(out, folder):
    manual = gdal.Warp("", MANUAL, format="MEM", outputBounds=BOTH, xRes=10, yRes=10, resampleAlg="average")
    manual = manual.ReadAsArray()
    relief = coloured(DHM25, folder, "swiss", cell_size=10)
    # DHM25's grid starts 12.5 m off the manual relief's: the colour relief's cells of the area both cover
    x0, y0 = 2628737.5, 1176012.5
    col, row = round((BOTH[0] - x0) / 10), round((y0 - BOTH[3]) / 10)
    relief = relief[row:row + manual.shape[0], col:col + manual.shape[1]]
    sheet([manual, relief], ["swisstopo's hand-drawn relief (SMR100)", "neural colour relief, swiss, from DHM25"],
          [f"Interlaken, 8.25 x 5 km, 10 m cells at 1:1. Relief and DHM25: {SWISSTOPO}.",
           f"Network trained on data: {network_attribution()}."], out)


def san_gabriel(out, folder):
    """The whole DEM, lowland to summits, at half its cells' resolution."""
    panels = []
    for name in ("swiss", "hypsometric"):
        image = Image.fromarray(coloured(SAN_GABRIEL, folder, name))
        panels.append(np.asarray(image.resize((image.width // 2, image.height // 2), Image.Resampling.LANCZOS)))
    sheet(panels, ["swiss", "hypsometric"],
          ["San Gabriel Mountains, California, 315-2295 m: SRTM 30 m (NASA/USGS, public domain), 36 x 19 km, "
           "shaded on its 30 m cells, drawn at 60 m.", f"Network trained on data: {network_attribution()}."], out)


def tables(out):
    """Each shipped table drawn as its chart: grey of the shading across, relative elevation up."""
    names = list(shipped_colour_tables())
    fig, axes = plt.subplots(1, len(names), figsize=(3.2 * len(names), 3.6))
    for ax, name in zip(axes, names):
        table = load_colour_table(name)
        lookup = table.lookup(256)[:, 1:, :3]   # grey levels 1 to 255: grey 0 to 1
        ax.imshow(lookup, origin="lower", extent=(0, 1, 0, 1), interpolation="nearest")
        greys, elevations = np.meshgrid(table.greys, table.elevations)
        ax.plot(greys.ravel(), elevations.ravel(), "o", mfc="none", mec="black", ms=4, mew=0.6)
        ax.set_title(name, fontsize=10, loc="left")
        if table.water is not None:
            ax.text(1, 1.02, " water ", transform=ax.transAxes, ha="right", va="bottom", fontsize=8,
                    bbox={"facecolor": np.array(table.water) / 255, "edgecolor": "none"})
        ax.set_xlabel("grey of the shading (0 darkest, 1 white)", fontsize=8)
        ax.set_ylabel("relative elevation (0 lowest, 1 highest)", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.text(0.5, 0.01, "The shipped colour tables (relief_shading_plugin/core/colours/*.csv); circles: their "
             "reference points.", ha="center", fontsize=7)
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    fig.savefig(out, dpi=100)
    plt.close(fig)
    print(f"wrote {out} ({os.path.getsize(out) // 1000} KB)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", default=os.path.join(ROOT, "docs"))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        interlaken(os.path.join(args.out, "colour_interlaken.png"), folder)
        san_gabriel(os.path.join(args.out, "colour_san_gabriel.png"), folder)
    tables(os.path.join(args.out, "colour_tables.png"))


if __name__ == "__main__":
    main()
