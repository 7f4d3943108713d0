"""Shade the validation region with an exported model through the plugin's core and score it.

    python -m training.evaluate MODEL.onnx SHADING.tif [--picture PNG] [--tile-size 256] [--config FILE] [--dem DEM]

Shades the whole training DEM at the model's cell size with `shade_dem` (what the plugin does),
writes it to SHADING.tif and prints the validation figures beside gdaldem's; the yardstick
../shared/eval/interlaken_metrics.py SHADING.tif must print the same.
"""
import argparse

import numpy as np
from osgeo import gdal

from relief_shading_plugin.core import ShadeOptions, load_model, shade_dem
from training.config import Config
from training.prepare import gdaldem_hillshades, prepare, warp
from training.validate import Validator

gdal.UseExceptions()


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("model")
    p.add_argument("shading", help="GeoTIFF to write (the whole DEM, shaded)")
    p.add_argument("--picture", help="PNG of manual | neural | hillshade on the validation region")
    p.add_argument("--config", help="JSON settings naming the data pair (default: Interlaken)")
    p.add_argument("--dem", help="the DEM to shade (default: the configuration's validation DEM, DHM25); the "
                                 "figures stay those of the yardstick, on DHM25's slopes")
    p.add_argument("--tile-size", type=int, help="input tile of the core (default: its large windows; 256: the paper's)")
    args = p.parse_args(argv)
    cfg = Config.load(args.config)
    model = load_model(args.model)
    pair = prepare(cfg.dem, cfg.relief, cfg.cell_size, cfg.validation_region, cfg.validation_region, 32)
    validator = Validator(pair, model.info.tiles.border, gdaldem_hillshades(pair))
    options = ShadeOptions(cell_size=model.info.cell_size_m, tile_size=args.tile_size, precision="float")
    result = shade_dem(args.dem or cfg.dem, args.shading, args.model, options)
    h, w = validator.manual.shape
    x0, cell, _, y1, _, _ = validator.geotransform
    strip, _ = warp(args.shading, (x0, y1 - h * cell, x0 + w * cell, y1), cell, validator.srs_wkt, "average")
    if gdal.Open(args.shading).GetRasterBand(1).DataType == gdal.GDT_Byte:
        strip /= 255.0
    strip = np.nan_to_num(strip, nan=0.0)   # cells without DEM (the strip's last row) count as 0, as in the yardstick
    print(f"shaded in {result.seconds:.1f} s, z range {result.z_range}")
    print(validator.table({model.info.name: validator.evaluate(strip)}))
    if args.picture:
        validator.picture(strip, args.picture, f"{model.info.name}: validation region E 2 635 000 - 2 637 000",
                          model.info.attribution)


if __name__ == "__main__":
    main()
