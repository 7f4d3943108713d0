"""A contact sheet of a model on every DEM in a folder, shaded through the plugin's core.

    python -m training.contact_sheet MODEL.onnx OUT.png [--dems DIR]

Each DEM is shaded with the plugin's defaults (its own cell size, the relative elevation range
chosen from its terrain) or a fixed --k-range, beside gdaldem -multidirectional for comparison.
"""
import argparse
import glob
import os
import tempfile

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from osgeo import gdal

from relief_shading_plugin.core import ShadeOptions, ShadingError, load_model, shade_dem
from training.config import ROOT

gdal.UseExceptions()
DEMS = os.path.join(ROOT, "..", "shared", "data", "dems")


def hillshade(dem):
    srs = gdal.Open(dem).GetSpatialRef()
    degrees = srs is not None and srs.IsGeographic()
    return gdal.DEMProcessing("", dem, "hillshade", format="MEM", multiDirectional=True, computeEdges=True,
                              scale=111120 if degrees else 1).ReadAsArray()


def neural(dem, model, folder, options=None):
    """The core's shading, or the core's message where it refuses the DEM."""
    out = os.path.join(folder, os.path.basename(dem))
    try:
        result = shade_dem(dem, out, model, options)
    except ShadingError as error:
        return None, str(error)
    return np.ma.masked_equal(gdal.Open(out).ReadAsArray(), 0), f"{result.cell_size_m:.0f} m cells"


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("model")
    p.add_argument("out")
    p.add_argument("--dems", default=DEMS)
    p.add_argument("--k-range", type=float, nargs=2, metavar=("K_MIN", "K_MAX"),
                   help="a fixed relative elevation range instead of the one chosen from each DEM")
    args = p.parse_args(argv)
    options = ShadeOptions(k_min=args.k_range[0], k_max=args.k_range[1]) if args.k_range else None
    attribution = load_model(args.model).info.attribution
    dems = sorted(glob.glob(os.path.join(args.dems, "*.tif")))
    fig, axes = plt.subplots(2, len(dems), figsize=(2.2 * len(dems), 5.0), squeeze=False)
    with tempfile.TemporaryDirectory() as folder:
        for column, dem in enumerate(dems):
            shading, note = neural(dem, args.model, folder, options)
            for row, (image, label) in enumerate(((shading, "neural"), (hillshade(dem), "gdaldem -multidir"))):
                ax = axes[row, column]
                if image is None:
                    ax.text(0.5, 0.5, note[:120], wrap=True, ha="center", va="center", fontsize=5)
                else:
                    ax.imshow(image, cmap="gray", vmin=0, vmax=255, interpolation="antialiased")
                ax.set_xticks([])
                ax.set_yticks([])
                if row == 0:
                    ax.set_title(f"{os.path.basename(dem)[:-4]}\n{note if image is not None else ''}", fontsize=6)
                if column == 0:
                    ax.set_ylabel(label, fontsize=7)
    fig.text(0.5, 0.01, f"Neural model trained on data: {attribution}. DEMs: see ../shared/data/README.md",
             ha="center", fontsize=7)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    fig.savefig(args.out, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
