"""The quality figures of a model with the plugin's defaults, as the project's issue 8 states them.

    python scripts/quality.py [MODEL.onnx] [--json OUT.json]

Shades through the core (what qgis_process runs) and prints:
- the yardstick strip shaded from DHM25 and from the Terrain Tiles DEM at CELL_SIZE=10, beside
  gdaldem -multidirectional of each DEM resampled (cubic) to 10 m;
- contrast: std(neural) / std(gdaldem hillshade 315/45) on every DEM in ../shared/data/dems;
- separate sheets: three San Gabriel crops shaded alone against the same cells of the whole DEM's
  shading, 30-cell borders left out (mean absolute difference in grey levels).
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np
from osgeo import gdal

from qgis_run import ROOT
from relief_shading_plugin.core import ShadeOptions, shade_dem
from relief_shading_plugin.core.model import DEFAULT_MODEL, shipped_models

gdal.UseExceptions()
SHARED = os.path.join(ROOT, "..", "shared")
DEMS = os.path.join(SHARED, "data", "dems")
INTERLAKEN = os.path.join(ROOT, "training", "data")
YARDSTICK = os.path.join(SHARED, "eval", "interlaken_metrics.py")
CROPS = ((0, 343, 400, 300), (700, 0, 400, 300), (400, 150, 400, 300))   # gdal_translate -srcwin
BORDER = 30


def yardstick(path):
    done = subprocess.run([sys.executable, YARDSTICK, path, "--json"], capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


def interlaken(model, tmp):
    """{dem: {"neural": figures, "gdaldem-multidir": figures of that DEM at 10 m}}"""
    rows = {}
    for name in ("dem_dhm25_25m", "dem_terraintiles_25m"):
        dem = os.path.join(INTERLAKEN, name + ".tif")
        neural = os.path.join(tmp, name + "_neural.tif")
        shade_dem(dem, neural, model, ShadeOptions(cell_size=10.0))
        resampled = gdal.Warp(os.path.join(tmp, name + "_10m.tif"), dem, xRes=10, yRes=10, resampleAlg="cubic")
        resampled = None
        hillshade = os.path.join(tmp, name + "_multidir.tif")
        subprocess.run(["gdaldem", "hillshade", "-q", "-compute_edges", "-multidirectional",
                        os.path.join(tmp, name + "_10m.tif"), hillshade], check=True)
        rows[name] = {"neural": yardstick(neural)["shading"], "gdaldem-multidir": yardstick(hillshade)["shading"]}
    return rows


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
    for dem, rows in result["interlaken"].items():
        for name, f in rows.items():
            print(f"yardstick, {dem:22s} {name:17s} r_relief {f['r_relief']:.3f}  r_detail {f['r_detail']:.3f}  "
                  f"flat_std {f['flat_std']:.3f}  ssim {f['ssim']:.3f}  detail_energy {f['detail_energy']:.2f}  "
                  f"edge_energy {f['edge_energy']:.2f}")
    for name, ratio in result["contrast"].items():
        print(f"contrast std(neural) / std(gdaldem), {name:36s} {ratio:.2f}")
    print("San Gabriel crops alone vs whole, mean abs difference (grey levels): "
          + ", ".join(f"{d:.1f}" for d in result["sheets_mad"]))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
