"""The quality figures of a model with the plugin's defaults: crispness, contrast and separate sheets.

    python scripts/quality.py [MODEL.onnx] [--json OUT.json]

Shades through the core (what qgis_process runs) and prints:
- the yardstick strip shaded at CELL_SIZE=10 from DHM25, DHM25 softened to 50 m and to 100 m
  (area-averaged to that cell, resampled cubic back to 25 m: a stand-in for the soft DEMs users
  have) and the Terrain Tiles DEM, beside gdaldem -multidirectional of each DEM resampled (cubic)
  to 10 m (the pictures of these: `python -m training.crispness_sheet`);
- contrast: std(neural) / std(gdaldem hillshade 315/45) on every DEM in ../shared/data/dems;
- separate sheets: three San Gabriel crops shaded alone against the same cells of the whole DEM's
  shading, 30-cell borders left out (mean absolute difference in grey levels).
"""
import argparse
import json
import os
import subprocess
import tempfile

import numpy as np
from osgeo import gdal

from qgis_run import ROOT
from relief_shading_plugin.core import shade_dem
from relief_shading_plugin.core.model import DEFAULT_MODEL, shipped_models
from training.crispness_sheet import shadings, yardstick, yardstick_dems

gdal.UseExceptions()
SHARED = os.path.join(ROOT, "..", "shared")
DEMS = os.path.join(SHARED, "data", "dems")
CROPS = ((0, 343, 400, 300), (700, 0, 400, 300), (400, 150, 400, 300))   # gdal_translate -srcwin
BORDER = 30


def interlaken(model, tmp):
    """{dem: {"neural": figures, "gdaldem-multidir": figures of that DEM at 10 m}}"""
    return {label: {kind: yardstick(path) for kind, path in shadings(model, dem, tmp).items()}
            for label, dem in yardstick_dems(tmp).items()}


def gdaldem_std(dem, tmp):
    srs = gdal.Open(dem).GetSpatialRef()
    scale = ["-s", "111120"] if srs is not None and srs.IsGeographic() else []
    out = os.path.join(tmp, "hillshade.tif")
    subprocess.run(["gdaldem", "hillshade", "-q", "-compute_edges", *scale, dem, out], check=True)
    values = gdal.Open(out).ReadAsArray()
    return float(values[values > 0].std())


def contrast(model, tmp):
    ratios = {}
    for name in sorted(f[:-4] for f in os.listdir(DEMS) if f.endswith(".tif")):
        out = os.path.join(tmp, name + ".tif")
        shade_dem(os.path.join(DEMS, name + ".tif"), out, model)
        values = gdal.Open(out).ReadAsArray()
        ratios[name] = float(values[values > 0].std()) / gdaldem_std(os.path.join(DEMS, name + ".tif"), tmp)
    return ratios


def sheets(model, tmp):
    whole_path = os.path.join(tmp, "san_gabriel_whole.tif")
    source = os.path.join(DEMS, "san_gabriel_mountains_30m.tif")
    shade_dem(source, whole_path, model)
    whole = gdal.Open(whole_path).ReadAsArray().astype(float)
    differences = []
    for col, row, width, height in CROPS:
        crop = gdal.Translate(os.path.join(tmp, "crop.tif"), source, srcWin=[col, row, width, height])
        crop = None
        out = os.path.join(tmp, "crop_neural.tif")
        shade_dem(os.path.join(tmp, "crop.tif"), out, model)
        alone = gdal.Open(out).ReadAsArray().astype(float)
        same = whole[row:row + height, col:col + width]
        inner = (slice(BORDER, -BORDER), slice(BORDER, -BORDER))
        differences.append(float(np.abs(alone[inner] - same[inner]).mean()))
    return differences


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("model", nargs="?", default=shipped_models().get(DEFAULT_MODEL))
    p.add_argument("--json")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        result = {"model": args.model, "interlaken": interlaken(args.model, tmp),
                  "contrast": contrast(args.model, tmp), "sheets_mad": sheets(args.model, tmp)}
    print(f"model {args.model}")
    print(f"{'yardstick strip, CELL_SIZE=10':24s}  network: r_relief r_detail flat_std ssim detail edge"
          "  |  gdaldem -multidirectional: r_relief r_detail ssim detail edge")
    for dem, row in result["interlaken"].items():
        f, h = row["neural"], row["gdaldem-multidir"]
        print(f"{dem:24s}  {f['r_relief']:.3f} {f['r_detail']:.3f} {f['flat_std']:.3f} {f['ssim']:.3f} "
              f"{f['detail_energy']:.2f} {f['edge_energy']:.2f}  |  {h['r_relief']:.3f} {h['r_detail']:.3f} "
              f"{h['ssim']:.3f} {h['detail_energy']:.2f} {h['edge_energy']:.2f}")
    for name, ratio in result["contrast"].items():
        print(f"contrast std(neural) / std(gdaldem), {name:36s} {ratio:.2f}")
    print("San Gabriel crops alone vs whole, mean abs difference (grey levels): "
          + ", ".join(f"{d:.1f}" for d in result["sheets_mad"]))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
