"""The fixtures the test modules share (pytest finds them here), and the settings of every run."""
import os
import signal
import zipfile

import pytest
from hypothesis import HealthCheck, settings
from osgeo import gdal

from dask_cluster import Cluster
from onnx_graphs import identity_crop, lambert_model, save
from rasters import INTERLAKEN, ROOT, crop_dem, dem
from scripts.water_polygons import INTERLAKEN_LAKES, water_polygons

gdal.UseExceptions()

os.environ.setdefault("PROJ_DATA", "/usr/share/proj")
# a run started in the background (nohup, some CI runners) inherits SIGINT ignored, and so would every
# command a test starts: the Ctrl-C tests need it to reach them
signal.signal(signal.SIGINT, signal.default_int_handler)
os.environ["GDAL_PAM_ENABLED"] = "NO"   # never write .aux.xml beside the read-only shared data
# a shared, busy machine: judge properties, not how fast examples are drawn
settings.register_profile("shared_machine", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("shared_machine")


def pytest_collection_modifyitems(config, items):
    """Without pytest-qgis (`-p no:pytest_qgis`, as `make mutants` runs the fast tests: QGIS does not
    survive its fork), the tests that need QGIS, in this process or as qgis_process with the packaged
    plugin, are skipped, not failed at setup."""
    if config.pluginmanager.has_plugin("pytest_qgis"):
        return
    no_qgis = pytest.mark.skip(reason="QGIS is not loaded (-p no:pytest_qgis)")
    for item in items:
        if any(name.startswith("qgis_") or name == "installed" for name in item.fixturenames):
            item.add_marker(no_qgis)


# --- models and DEMs -------------------------------------------------------------------------------------


@pytest.fixture(scope="session")
def models(tmp_path_factory):
    """Paths of tiny exact models: identity crop (256 -> 156 cells) and Lambert shading from 315 degrees."""
    folder = tmp_path_factory.mktemp("models")
    return {"identity": save(identity_crop(), folder, "identity"),
            "lambert": save(lambert_model(), folder, "lambert")}


@pytest.fixture(scope="session")
def san_gabriel():
    return dem("san_gabriel_mountains_30m")


@pytest.fixture(scope="module")
def piece(san_gabriel, tmp_path_factory):
    """A 700 x 400 piece of the San Gabriel Mountains, copied: the tests never write beside shared data."""
    return crop_dem(san_gabriel, tmp_path_factory.mktemp("dem") / "piece.tif", 300, 100, 700, 400)


@pytest.fixture(scope="module")
def terrain(san_gabriel, tmp_path_factory):
    """The San Gabriel Mountains resampled to 2000 x 1075 cells of 18 m, with holes: a lake, a strip and
    a missing corner larger than the reach of the fill."""
    path = str(tmp_path_factory.mktemp("dem") / "terrain.tif")
    gdal.Warp(path, san_gabriel, width=2000, height=1075, resampleAlg="cubic", outputType=gdal.GDT_Float32,
              dstNodata=-9999, creationOptions=["TILED=YES"])
    dataset = gdal.Open(path, gdal.GA_Update)
    z = dataset.ReadAsArray()
    z[300:380, 500:900] = -9999
    z[:, 1200:1215] = -9999
    z[700:, 1400:] = -9999
    dataset.GetRasterBand(1).WriteArray(z)
    dataset = None
    return path


@pytest.fixture(scope="module")
def lakes(tmp_path_factory):
    """Lake Thun and Lake Brienz: polygons of the Interlaken DEM's own flats (scripts/water_polygons.py)."""
    if not os.path.exists(INTERLAKEN):
        pytest.skip("the shared data is not here")
    return water_polygons(INTERLAKEN, str(tmp_path_factory.mktemp("water") / "lakes.gpkg"), **INTERLAKEN_LAKES)


@pytest.fixture
def out_dir(tmp_path):
    """The output folder; whatever a run does, it leaves nothing there but OUTPUT."""
    folder = tmp_path / "out"
    folder.mkdir()
    yield folder
    assert [name for name in os.listdir(folder) if name != "out.tif"] == [], "no partial output left"


# --- QGIS: the registered provider, the packaged plugin ----------------------------------------------------


@pytest.fixture(scope="module")
def provider(qgis_processing):
    """The plugin's provider in QGIS's processing registry, for processing.run (tests/processing_run.py)."""
    from qgis.core import QgsApplication   # here: the core's tests run without QGIS
    from relief_shading_plugin.provider import NeuralHillshadeProvider
    registry = QgsApplication.processingRegistry()
    provider = NeuralHillshadeProvider()   # referenced here, or Python would collect it
    registry.addProvider(provider)
    yield provider
    if registry.providerById(NeuralHillshadeProvider.ID):
        registry.removeProvider(NeuralHillshadeProvider.ID)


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


# --- a Dask cluster ----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A scheduler and two workers (tests/dask_cluster.py), for the module's tests."""
    cluster = Cluster(tmp_path_factory.mktemp("cluster"), workers=2)
    yield cluster
    cluster.stop()
