"""No GDAL dataset that the core or its cache hands out crashes the process that holds it. Each case runs
in a process of its own, which must exit 0: a use of freed memory shows as a crash as the process exits.

- A VRT resampled from the DEM, or from the cache's pyramid, reads on after the DEM, the pyramid and the
  cache are dropped (GDAL's VRT keeps a reference on what it reads), and a failure's traceback may hold
  it till the interpreter ends, destroyed in whatever order Python finalises.
- QgsApplication.exitQgis() closes every dataset GDAL has open, whoever holds it: a Python handle on one
  crashes the interpreter as it exits (a failing test's traceback past pytest-qgis's exit did). A
  ShadingCache kept past QGIS's exit, as the live view keeps its own, holds no dataset.
"""
import contextlib
import os
import subprocess
import sys

import pytest

from rasters import crop_dem, dem
from relief_shading_plugin.core import Report, shade_dem
from shading import LAMBERT
from scripts.water_polygons import KATTEGAT_SEA, water_polygons

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PYRAMID_CELLS = 250.0   # metres: 2.7 times the Kattegat DEM's 3 arc-seconds north-south, read from its pyramid

OUTLIVING_THEIR_SOURCE = """
import gc, os, sys
import numpy as np
from osgeo import gdal
from relief_shading_plugin.core import ShadingCache
from relief_shading_plugin.core.grid import ground_cells, native_grid, shading_grid
from relief_shading_plugin.core.raster_io import resampled
gdal.UseExceptions()
source, folder, cells = sys.argv[1], sys.argv[2], float(sys.argv[3])

def handed_out():
    '''VRTs resampled from the DEM and from the cache's pyramid, and what they read while all is open.'''
    dataset = gdal.Open(source)
    native = native_grid(dataset)
    grid = shading_grid(native, ground_cells(dataset), cells)
    cache = ShadingCache(os.path.join(folder, "cache"))
    pyramid = cache.pyramid(dataset, 1, native, grid)
    assert pyramid is not None, "no pyramid at these cells"
    vrts = []
    for name, read_from in (("from_dem", None), ("from_pyramid", pyramid)):
        os.makedirs(os.path.join(folder, name))
        vrts.append(resampled(dataset, 1, grid, os.path.join(folder, name), read_from))
    return vrts, [vrt.GetRasterBand(1).ReadAsArray() for vrt in vrts]

def fail_holding(vrts):
    raise AssertionError("a failure whose traceback holds the VRTs")

vrts, read_before = handed_out()   # the DEM, the pyramid and the cache are dropped with its frame
gc.collect()
clutter = [np.random.rand(256, 256) for _ in range(64)]   # takes the memory of anything freed too early
for vrt, values in zip(vrts, read_before):
    assert np.array_equal(vrt.GetRasterBand(1).ReadAsArray(), values)
try:
    fail_holding(vrts)
except AssertionError as error:
    held = error   # a global: its traceback keeps the VRTs till the interpreter ends
del vrts
print("read on", flush=True)
"""

QUITTING_QGIS_WITH_A_CACHE = """
import gc, os, sys
from osgeo import gdal
from qgis.core import QgsApplication
app = QgsApplication([], False)
app.initQgis()
from relief_shading_plugin.core import ShadeOptions, ShadingCache, shade_dem
from relief_shading_plugin.core.model import shipped_models
source, sea, folder, cells = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
cache = ShadingCache(os.path.join(folder, "cache"))   # a global, as the live view's lasts as long as QGIS
for name, cell_size in (("a", cells), ("b", cells * 1.2), ("c", cells)):
    shade_dem(source, os.path.join(folder, name + ".tif"), shipped_models()["analytic_lambert"],
              ShadeOptions(cell_size=cell_size, water=sea), cache=cache)
gc.collect()
print(sum(isinstance(thing, gdal.Dataset) for thing in gc.get_objects()), "datasets open", flush=True)
app.exitQgis()
print("QGIS exited", flush=True)
"""


def _run(script, *args):
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    done = subprocess.run([sys.executable, "-c", script, *map(str, args)], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, f"exit {done.returncode}:\n{done.stdout[-2000:]}\n{done.stderr[-3000:]}"
    return done.stdout


def test_a_resampled_dem_reads_on_after_the_dem_and_the_cache_are_dropped(tmp_path):
    assert "read on" in _run(OUTLIVING_THEIR_SOURCE, dem("kattegat_coast_lowland_3arcsec"), tmp_path, PYRAMID_CELLS)


@pytest.mark.slow
def test_quitting_qgis_with_a_cache_of_views_ends_the_process_cleanly(tmp_path):
    """Views through one cache at cells that read the pyramid, with water; then QGIS exits, the cache alive."""
    source = dem("kattegat_coast_lowland_3arcsec")
    sea = water_polygons(source, str(tmp_path / "sea.gpkg"), **KATTEGAT_SEA)
    said = _run(QUITTING_QGIS_WITH_A_CACHE, source, sea, tmp_path, PYRAMID_CELLS)
    assert "0 datasets open" in said and "QGIS exited" in said
    pyramids = os.listdir(tmp_path / "cache")
    assert len(pyramids) == 1 and "dem.vrt.ovr" in os.listdir(tmp_path / "cache" / pyramids[0])


class StopsMidRun(Report):
    """Fails at the first progress, as a read or a write that fails mid-run would."""

    def progress(self, fraction):
        raise RuntimeError("stopped mid-run")


def _open_files_under(folder):
    links = []
    for fd in os.listdir("/proc/self/fd"):
        with contextlib.suppress(OSError):   # the descriptor that listed them is closed by now
            links.append(os.readlink(os.path.join("/proc/self/fd", fd)))
    return sorted(link for link in links if link.startswith(str(folder)))


@pytest.mark.parametrize("holes", [False, True], ids=["whole DEM", "DEM with holes, filled in the run folder"])
def test_a_failed_run_lets_go_of_its_files_while_its_error_is_kept(tmp_path, holes):
    """The error of a failed run is kept (a dialog, a log, a test holds it); the datasets of the frames it
    went through are closed all the same: a file of the run left open could not be removed or its disk
    unmounted, and a dataset closed after QGIS's exit crashes the process."""
    source = crop_dem(dem("mount_st_helens_volcano_30m" if holes else "san_gabriel_mountains_30m"),
                      tmp_path / "dem.tif", 0, 0, 300, 300)
    run_folder = tmp_path / "run"
    run_folder.mkdir()
    with pytest.raises(RuntimeError, match="stopped mid-run") as failed:
        shade_dem(source, str(tmp_path / "shading.tif"), LAMBERT, None, StopsMidRun(), str(run_folder))
    assert failed.value.__traceback__ is not None   # kept, with its frames
    assert _open_files_under(tmp_path) == []
