import subprocess

import numpy as np

from rasters import read
from relief_shading_plugin.core import ShadeOptions, shade_dem


def test_azimuth_135_lights_from_the_lower_right(san_gabriel, tmp_path):
    neural = str(tmp_path / "neural.tif")
    shade_dem(san_gabriel, neural, "models/analytic_lambert.onnx", ShadeOptions(azimuth=135))
    shading = read(neural)[0].astype(float)
    correlation = {}
    for azimuth in (135, 315):
        hillshade = str(tmp_path / f"gdaldem{azimuth}.tif")
        subprocess.run(["gdaldem", "hillshade", "-q", "-compute_edges", "-az", str(azimuth), san_gabriel,
                        hillshade], check=True)
        correlation[azimuth] = np.corrcoef(shading.ravel(), read(hillshade)[0].astype(float).ravel())[0, 1]
    assert correlation[135] > 0.85 and correlation[315] < -0.5, correlation
