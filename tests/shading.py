"""A DEM shaded by the core into a test's folder and read back; the models the tests shade with, and the
grey levels of black and white."""
from typing import NamedTuple

import numpy as np
from osgeo import gdal

from rasters import read
from recorder import Recorder
from relief_shading_plugin.core import ShadeOptions, ShadeResult, shade_dem
from relief_shading_plugin.core.model import shipped_models

gdal.UseExceptions()

LAMBERT = "models/analytic_lambert.onnx"   # Lambert's law, exact and fast
NETWORK = shipped_models()["neural_swisstopo_smr100"]   # the shipped network
BLACK, WHITE = 1, 255   # shading 0 and 1 as grey levels (0 is nodata)


class Shading(NamedTuple):
    levels: np.ndarray   # the output's grey levels, as floats
    dataset: gdal.Dataset   # the output, open
    result: ShadeResult   # what shade_dem returned
    report: Recorder   # what the run said


def shade_dem_and_read(dem, model, tmp_path, name="out", report=None, **options):
    """shade_dem of `dem` with `model` and ShadeOptions(**options) into tmp_path/name.tif, read back."""
    report = Recorder() if report is None else report
    path = str(tmp_path / f"{name}.tif")
    result = shade_dem(dem, path, model, ShadeOptions(**options), report)
    levels, dataset = read(path)
    return Shading(levels.astype(float), dataset, result, report)
