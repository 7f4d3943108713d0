"""The packaged plugin, installed from dist/neural_hillshade.zip, run from the shell by qgis_process."""
import os
import zipfile

import numpy as np
import pytest
from osgeo import gdal

from qgis_run import ROOT, qgis_process, shade
from rasters import dem

ZIP = os.path.join(ROOT, "dist", "neural_hillshade.zip")


def tree_file(name):
    """The file of this tree that `make package` puts at `name` in the zip."""
    inside = name.split("/", 1)[1]
    if inside == "metadata.txt" or inside.startswith("models/"):
        return os.path.join(ROOT, inside)
    return os.path.join(ROOT, "relief_shading_plugin", inside)


def assert_zip_is_the_tree(archive):
    """Every file of the zip is the tree's, byte for byte, and every file of the plugin's folder is in it:
    these tests run the code as it is now, not a zip left from an earlier build."""
    names = {name for name in archive.namelist() if not name.endswith("/")}
    stale = [name for name in names if not os.path.isfile(tree_file(name))
             or archive.read(name) != open(tree_file(name), "rb").read()]
    plugin = os.path.join(ROOT, "relief_shading_plugin")
    missing = [path for folder, dirs, files in os.walk(plugin) if "__pycache__" not in folder for path in
               (os.path.relpath(os.path.join(folder, file), plugin) for file in files)
               if "neural_hillshade/" + path not in names]
    assert not stale and not missing, f"{ZIP} is not this tree (run make package): differs {stale}, lacks {missing}"


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The zip unpacked into a fresh plugins folder, as QGIS's "Install from ZIP" does."""
    assert os.path.exists(ZIP), "make package writes the zip (make test runs it first)"
    with zipfile.ZipFile(ZIP) as archive:
        assert_zip_is_the_tree(archive)
        names = archive.namelist()
        assert {name.split("/")[0] for name in names} == {"neural_hillshade"}
        assert "neural_hillshade/metadata.txt" in names and "neural_hillshade/models/analytic_lambert.onnx" in names
        folder = tmp_path_factory.mktemp("plugins")
        archive.extractall(folder)
    metadata = open(folder / "neural_hillshade" / "metadata.txt").read()
    assert "hasProcessingProvider=yes" in metadata and "qgisMinimumVersion=3.22" in metadata
    return str(folder), str(tmp_path_factory.mktemp("profile") / "profile")


def bounds(dataset):
    x0, dx, _, y0, _, dy = dataset.GetGeoTransform()
    return np.array([x0, y0 + dy * dataset.RasterYSize, x0 + dx * dataset.RasterXSize, y0])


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
