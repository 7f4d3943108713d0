"""Byte for byte as at commit BASE: the same runs, shaded with this tree and with the tree of BASE,
give the same files, so that a change of the code's shape or a faster path changes no pixel. BASE is
the last commit that changed pixels on purpose and moves only with such a change; a path that moves
cells within a tolerance is held to it by a test of its own (tests/test_speed_paths.py: the tone
controls in float32 within one grey level).

Both trees shade with this tree's models, so the comparison stays meaningful when a new network is
shipped; the tree of BASE is unpacked from git into a temporary folder. Through the core (every DEM of
../shared/data/dems, cropped to at most CROP cells a side, with several parameter sets), qgis_process,
and the command line in one process and on a cluster of two workers.
"""
import json
import os
import shutil
import subprocess
import sys
import tarfile

import pytest
from osgeo import gdal, ogr, osr

from qgis_run import shade as qgis_shade
from rasters import DEMS, ROOT

gdal.UseExceptions()
ogr.UseExceptions()
osr.UseExceptions()

BASE = "6838072"   # the last commit that changed pixels on purpose: an extent's tiles in rows and columns
CROP = 300
NETWORK = os.path.join(ROOT, "models", "neural_swisstopo_smr100.onnx")
SHADE = os.path.join(ROOT, "tests", "identity_shade.py")
# every parameter set on a projected DEM and on a geographic one with holes (sea); the rest on every DEM
ALL_SETS = ("san_gabriel_mountains_30m", "kattegat_coast_lowland_3arcsec")


def _tree_of(commit, folder):
    """The files of `commit` (code and scripts; the models are this tree's) in `folder`."""
    archive = folder / "tree.tar"
    try:
        with open(archive, "wb") as out:
            subprocess.run(["git", "archive", commit, "relief_shading_plugin", "neural_hillshade_cli", "metadata.txt"],
                           cwd=ROOT, stdout=out, stderr=subprocess.PIPE, check=True)
    except (OSError, subprocess.CalledProcessError) as error:
        pytest.skip(f"commit {commit} is not in this clone ({error}): fetch the full history to compare")
    tree = folder / "tree"
    with tarfile.open(archive) as files:   # Python 3.12+ warns without a filter; 3.11.2 (Debian 12) has none
        files.extractall(tree, **({"filter": "data"} if hasattr(tarfile, "data_filter") else {}))
    os.symlink(os.path.join(ROOT, "models"), tree / "models")
    return str(tree)


@pytest.fixture(scope="module")
def trees(tmp_path_factory):
    """{"before": the tree of BASE, "after": this one}."""
    return {"before": _tree_of(BASE, tmp_path_factory.mktemp("base")), "after": ROOT}


def _crop(name, folder):
    source = gdal.Open(os.path.join(DEMS, name + ".tif"))
    width, height = min(CROP, source.RasterXSize), min(CROP, source.RasterYSize)
    col, row = (source.RasterXSize - width) // 2, (source.RasterYSize - height) // 2
    return gdal.Translate(str(folder / f"{name}.tif"), source, srcWin=[col, row, width, height]).GetDescription()


def _corner(dataset, col, row):
    x0, dx, _, y0, _, dy = dataset.GetGeoTransform()
    return x0 + col * dx, y0 + row * dy


def _extent(path):
    """A rectangle inside the DEM, its edges between cells, in the DEM's CRS."""
    dataset = gdal.Open(path)
    (x0, y1), (x1, y0) = (_corner(dataset, dataset.RasterXSize * f, dataset.RasterYSize * g)
                          for f, g in ((0.2, 0.15), (0.83, 0.7)))
    return [x0, y0, x1, y1]


def _lakes(path, folder):
    """Two lakes as polygons in a GeoPackage, in the DEM's CRS: one rectangle, and one drawn in two
    touching pieces."""
    dataset = gdal.Open(path)
    width, height = dataset.RasterXSize, dataset.RasterYSize
    source = ogr.GetDriverByName("GPKG").CreateDataSource(str(folder / (os.path.basename(path)[:-4] + ".gpkg")))
    srs = osr.SpatialReference(wkt=dataset.GetProjection()) if dataset.GetProjection() else None
    layer = source.CreateLayer("lakes", srs, ogr.wkbPolygon)
    for box in ((0.1, 0.6, 0.35, 0.85), (0.55, 0.1, 0.75, 0.3), (0.75, 0.1, 0.9, 0.25)):
        (a, b), (c, d) = _corner(dataset, width * box[0], height * box[1]), _corner(dataset, width * box[2],
                                                                                     height * box[3])
        feature = ogr.Feature(layer.GetLayerDefn())
        feature.SetGeometry(ogr.CreateGeometryFromWkt(f"POLYGON(({a} {b},{c} {b},{c} {d},{a} {d},{a} {b}))"))
        layer.CreateFeature(feature)
    name = source.GetDescription()
    source = None
    return name


def _ground_cell(path):
    from relief_shading_plugin.core.grid import ground_cells
    cells = ground_cells(gdal.Open(path))
    return min(cells.x_m, cells.y_m)


def _parameter_sets(name, path, folder):
    sets = {"defaults": {}, "turned": {"azimuth": 200.0}}
    if name not in ALL_SETS:
        return sets
    lakes = _lakes(path, folder)
    return {**sets,
            "controls": {"aerial_perspective": 0.4, "contrast": 1.3, "brightness": 0.2, "flat_detail": 0.5},
            "water": {"water": lakes, "contrast": 0.8, "brightness": 0.1},
            "water-nodata": {"water": lakes, "water_layer": "lakes", "water_nodata": True, "azimuth": 100.0},
            "extent": {"extent": _extent(path)},
            "extent-turned-water": {"extent": _extent(path), "azimuth": 260.0, "water": lakes},
            "cell-size": {"cell_size": round(_ground_cell(path) * 1.6, 3), "azimuth": 30.0},
            "map-scale": {"map_scale": 700000.0},
            "ranges-paper-tiles": {"k_min": 0.1, "k_max": 0.5, "z_min": 0.0, "z_max": 3000.0, "tile_size": 256,
                                   "blend": 10},
            "k-min-alone": {"k_min": 0.2, "precision": "float", "device": "cpu"}}


def _shade_all(trees, jobs_by_tree):
    """Each tree's jobs in a process of its own (the two at once); both must succeed."""
    running = []
    for tree, jobs in jobs_by_tree.items():
        jobs_file = os.path.join(os.path.dirname(jobs[0]["output"]), "jobs.json")
        json.dump(jobs, open(jobs_file, "w"))
        running.append(subprocess.Popen([sys.executable, SHADE, trees[tree], jobs_file], stdout=subprocess.PIPE,
                                        stderr=subprocess.PIPE, text=True, env=_env(trees[tree])))
    for process in running:
        _, errors = process.communicate(timeout=600)
        assert process.returncode == 0, errors[-3000:]


def _env(tree):
    # first on the path of this process and of every process it starts (a cluster's workers)
    return dict(os.environ, PYTHONPATH=tree, GDAL_PAM_ENABLED="NO")


def _bytes(path):
    with open(path, "rb") as file:
        return file.read()


def test_the_core_shades_every_dem_as_before(trees, tmp_path):
    jobs = {tree: [] for tree in trees}
    for tree in trees:
        (tmp_path / tree).mkdir()
    for name in sorted(file[:-4] for file in os.listdir(DEMS) if file.endswith(".tif")):   # not GDAL's .aux.xml
        path = _crop(name, tmp_path)
        for label, options in _parameter_sets(name, path, tmp_path).items():
            for tree in trees:
                jobs[tree].append({"dem": path, "model": NETWORK, "options": options,
                                   "output": str(tmp_path / tree / f"{name}-{label}.tif")})
    assert len(jobs["after"]) == 2 * 5 + 11 * 2
    _shade_all(trees, jobs)
    differ = [os.path.basename(after["output"]) for before, after in zip(jobs["before"], jobs["after"])
              if _bytes(before["output"]) != _bytes(after["output"])]
    assert differ == []
    same = {}   # each parameter set tells: no two runs write the same file
    for job in jobs["after"]:
        same.setdefault(_bytes(job["output"]), []).append(os.path.basename(job["output"]))
    assert [names for names in same.values() if len(names) > 1] == []


@pytest.fixture(scope="module")
def piece(tmp_path_factory):
    folder = tmp_path_factory.mktemp("piece")
    path = _crop("san_gabriel_mountains_30m", folder)
    return path, _lakes(path, folder)


def _cli(tree, arguments):
    """The command line of `tree`, as its own process (a cluster's workers import that tree too)."""
    code = "import sys; from neural_hillshade_cli.main import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, *arguments], capture_output=True, text=True, timeout=600,
                          env=_env(tree), cwd=tree)   # python -c imports from its working folder first


@pytest.mark.parametrize("where", [[], ["--workers", "2", "--block-size", "128"]], ids=["one-process", "cluster"])
def test_the_command_line_writes_the_same_file_as_before(trees, piece, tmp_path, where):
    dem, lakes = piece
    options = ["--map-scale", "60000", "--contrast", "1.2", "--aerial-perspective", "0.3", "--water", lakes,
               "--azimuth", "290", *where]
    outputs = {}
    for tree in trees:
        outputs[tree] = tmp_path / tree / "out.tif"
        outputs[tree].parent.mkdir()
        done = _cli(trees[tree], [*options, dem, str(outputs[tree])])
        assert done.returncode == 0, done.stderr[-3000:]
    assert _bytes(outputs["before"]) == _bytes(outputs["after"])


def _plugin_folder(tree, folder):
    """A plugins folder holding `tree`'s plugin as make package lays it out (this tree's models)."""
    plugin = folder / "neural_hillshade"
    shutil.copytree(os.path.join(tree, "relief_shading_plugin"), plugin,
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(os.path.join(tree, "metadata.txt"), plugin)
    (plugin / "models").mkdir()
    for model in ("neural_swisstopo_smr100.onnx", "neural_swisstopo_smr100_25m.onnx", "analytic_lambert.onnx"):
        shutil.copy(os.path.join(ROOT, "models", model), plugin / "models")
    return str(folder)


def test_qgis_process_writes_the_same_file_as_before(trees, piece, tmp_path):
    dem, lakes = piece
    parameters = {"INPUT": dem, "MAP_SCALE": 60000, "CONTRAST": 1.2, "BRIGHTNESS": -0.2, "WATER": lakes,
                  "WATER_NODATA": "true", "EXTENT": ",".join(map(str, (_extent(dem)[i] for i in (0, 2, 1, 3))))}
    outputs = {}
    for tree in trees:
        outputs[tree] = str(tmp_path / f"{tree}.tif")
        plugins = _plugin_folder(trees[tree], tmp_path / f"plugins-{tree}")
        qgis_shade({**parameters, "OUTPUT": outputs[tree]}, plugins, str(tmp_path / f"profile-{tree}"))
    assert _bytes(outputs["before"]) == _bytes(outputs["after"])
