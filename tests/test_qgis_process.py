"""The packaged plugin, installed from dist/neural_hillshade.zip, run from the shell by qgis_process."""
import os

import numpy as np
import pytest
from osgeo import gdal

from qgis_run import qgis_process, shade
from rasters import bounds, dem

gdal.UseExceptions()


@pytest.mark.parametrize("name", ["san_gabriel_mountains_30m", "dallas_flat_lowland_3arcsec",
                                  "maunga_whau_tiny_nocrs_10m"])
def test_shades_projected_geographic_and_unreferenced_dems(installed, tmp_path, name):
    source, output = dem(name), str(tmp_path / "out.tif")
    _, results = shade({"INPUT": source, "AZIMUTH": 135, "OUTPUT": output}, *installed)
    assert results["results"]["OUTPUT"] == output
    shaded, original = gdal.Open(output), gdal.Open(source)
    assert shaded.RasterXSize == original.RasterXSize   # geographic: more rows, for square ground cells
    assert (shaded.RasterYSize == original.RasterYSize) == (name != "dallas_flat_lowland_3arcsec")
    np.testing.assert_allclose(bounds(shaded), bounds(original), rtol=0, atol=1e-6)
    assert shaded.GetRasterBand(1).ReadAsArray().max() > 1
    if original.GetProjection():
        assert shaded.GetSpatialRef().IsSame(original.GetSpatialRef())
    else:
        assert shaded.GetProjection() == ""
        assert any("no coordinate reference system" in w for w in results["log"]["warning"])


def test_errors_reach_the_shell(installed, tmp_path):
    done, _ = shade({"INPUT": dem("san_gabriel_mountains_30m"), "BAND": 3, "OUTPUT": str(tmp_path / "out.tif")},
                    *installed, check=False)
    assert done.returncode != 0
    assert "band 3 does not exist" in done.stdout + done.stderr
    assert os.listdir(tmp_path) == []


def test_help_speaks_to_cartographers(installed):
    done = qgis_process(["help", "neuralhillshade:shade"], *installed)
    assert "Neural hillshade" in done.stdout and "K max" in done.stdout and "AZIMUTH" in done.stdout


def test_output_set_to_the_input_dem_is_refused_from_the_shell(installed, tmp_path):
    dem_path = tmp_path / "dem.tif"
    dem_path.write_bytes(open(dem("mount_st_helens_volcano_30m"), "rb").read())
    before = dem_path.read_bytes()
    done, _ = shade({"INPUT": str(dem_path), "OUTPUT": str(dem_path)}, *installed, check=False)
    assert done.returncode != 0 and "would destroy it" in done.stdout + done.stderr
    assert dem_path.read_bytes() == before and os.listdir(tmp_path) == ["dem.tif"]
