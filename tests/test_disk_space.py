"""A full disk: one line naming the folder the user chose and the space the run needs, in the core, in
QGIS and on the command line: before the work for all the files of the run together, and when the
disk fills during it, for the output and for a temporary file alike; nothing left behind. Real full
disks are small tmpfs mounts (root only); the core's checks also by a fake disk."""
import contextlib
import os
import shutil
import subprocess
import tempfile

import pytest
from qgis.core import QgsProcessingException

from command_line import cli, cli_meanwhile
from lake_valley import LAKE, box, polygons, valley
from processing_run import run
from rasters import crop_dem, dem
from relief_shading_plugin.core import Report, ShadeOptions, ShadingError, shade_dem, space
from shading import LAMBERT
NOT_ENOUGH = r"Not enough space in {folder}: the shading of 160 x 120 cells needs up to 0\.0 MB there"
LIBTIFF_FULL_DISK = "_tiffSeekProc: No space left on device."
FILL = "with contextlib.suppress(OSError), open({path!r}, 'wb') as other: other.write(bytes(shutil.disk_usage({disk!r}).free))"


@pytest.fixture
def small_dem(tmp_path):
    """160 x 120 cells: a shading of 19 200 bytes at most."""
    return crop_dem(dem("san_gabriel_mountains_30m"), tmp_path / "dem.tif", 100, 100, 160, 120)


@contextlib.contextmanager
def tiny_disk(folder, size):
    """A tmpfs of `size` at `folder`: a disk that really fills up."""
    folder.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)],
                                           capture_output=True).returncode:
        pytest.skip("a real full disk needs root and tmpfs")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=True)


class FillsTheDisk(Report):
    """Fills the output's disk at the first progress, as another program writing there would."""

    def __init__(self, folder):
        self.folder = folder

    def progress(self, fraction):
        with contextlib.suppress(OSError), open(self.folder / "other program", "wb") as other:
            while True:
                other.write(b"\0" * 65536)
                other.flush()


def free_in(folder, free, monkeypatch):
    """`folder` seen by the space checks as a disk with `free` bytes free."""
    real = shutil.disk_usage
    monkeypatch.setattr(space.shutil, "disk_usage", lambda path: real(path)._replace(free=free)
                        if os.path.samefile(path, folder) else real(path))


def test_the_core_refuses_before_the_work_when_the_space_is_short(small_dem, tmp_path, monkeypatch):
    folder = tmp_path / "out"
    folder.mkdir()
    free_in(folder, 19199, monkeypatch)
    with pytest.raises(ShadingError, match=NOT_ENOUGH.format(folder=folder) + r" and 0\.0 MB are free"):
        shade_dem(small_dem, str(folder / "shading.tif"), LAMBERT)
    assert os.listdir(folder) == []
    free_in(folder, 19200, monkeypatch)
    shade_dem(small_dem, str(folder / "shading.tif"), LAMBERT)   # just enough
    assert os.listdir(folder) == ["shading.tif"]


def test_a_disk_that_fills_during_the_run_gets_the_same_line(small_dem, tmp_path):
    with tiny_disk(tmp_path / "disk", "1m") as disk:
        with pytest.raises(ShadingError, match=NOT_ENOUGH.format(folder=disk)):
            shade_dem(small_dem, str(disk / "shading.tif"), LAMBERT, ShadeOptions(), FillsTheDisk(disk))
        assert os.listdir(disk) == ["other program"]


def test_qgis_says_it_in_one_line(provider, small_dem, tmp_path):
    with tiny_disk(tmp_path / "disk", "16k") as disk:
        with pytest.raises(QgsProcessingException) as refused:
            run({"INPUT": small_dem, "MODEL_FILE": LAMBERT, "OUTPUT": str(disk / "shading.tif")})
        assert "\n" not in str(refused.value) and os.listdir(disk) == []
        assert refused.match(NOT_ENOUGH.format(folder=disk))


def test_the_command_line_says_it_in_one_line(small_dem, tmp_path):
    with tiny_disk(tmp_path / "disk", "16k") as disk:
        done = cli(small_dem, disk / "shading.tif", "--model-file", LAMBERT)
        assert done.returncode == 2 and os.listdir(disk) == []
        assert done.stderr.startswith(f"neural-hillshade: error: Not enough space in {disk}: ")   # not its run folder
        assert done.stderr.count("\n") == 1 and "MB are free" in done.stderr


def test_the_files_of_a_run_are_checked_together_before_the_work(tmp_path, monkeypatch):
    """The shading (14,400 bytes), the DEM's copy with its holes filled (one tile of 256 x 256 cells of 32
    bits: 262,144) and the water mask (57,600), with the temporary folder on the output's disk."""
    source, _ = valley(tmp_path, holes=(slice(0, 5), slice(0, 5)))
    lake = polygons(tmp_path, [box(LAKE[0].start, LAKE[0].stop, LAKE[1].start, LAKE[1].stop)])
    folder = tmp_path / "out"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    free_in(folder, 334143, monkeypatch)
    with pytest.raises(ShadingError) as refused:
        shade_dem(source, str(folder / "shading.tif"), LAMBERT, ShadeOptions(water=lake))
    assert str(refused.value) == (
        f"Not enough space in {folder}: the shading of 120 x 120 cells, together with the DEM's copy with its holes "
        "filled and the water mask, needs up to 0.3 MB there and 0.3 MB are free. Free some space or choose a "
        "folder on another disk.")
    assert os.listdir(folder) == []
    free_in(folder, 334144, monkeypatch)
    shade_dem(source, str(folder / "shading.tif"), LAMBERT, ShadeOptions(water=lake))
    assert os.listdir(folder) == ["shading.tif"]


class LeavesTheFillNoRoom(Report):
    """Once the run is planned, leaves as much room on `disk` as the DEM's copy with its holes filled
    takes (a tile of 256 x 256 cells of 32 bits): not enough for the file's header besides."""

    def __init__(self, disk):
        self.disk = disk

    def info(self, message):
        if message.startswith("Shading "):
            free = shutil.disk_usage(self.disk).free
            with open(self.disk / "other program", "wb") as other:
                other.write(bytes(free - 4 * 256 * 256))


def test_a_temporary_file_that_fills_the_disk_gets_the_same_line(small_dem, tmp_path):
    """The DEM's copy with its holes filled, in the hidden run folder of the command line: the line names
    the folder that holds it."""
    from osgeo import gdal
    gdal.UseExceptions()
    holes = gdal.Open(small_dem, gdal.GA_Update)
    holes.GetRasterBand(1).SetNoDataValue(float(holes.ReadAsArray()[0, 0]))
    holes = None
    with tiny_disk(tmp_path / "disk", "1m") as disk:
        run_folder = disk / ".shading.tif.partial"
        run_folder.mkdir()
        with pytest.raises(ShadingError) as refused:
            shade_dem(small_dem, str(disk / "shading.tif"), LAMBERT, None, LeavesTheFillNoRoom(disk), run_folder)
        assert str(refused.value).startswith(f"Not enough space in {disk}: the DEM's copy with its holes filled "
                                             "needs up to 0.3 MB there and 0.0 MB are free.")
        assert not (disk / "shading.tif").exists()


def test_the_command_line_counts_its_cog_before_the_work(small_dem, tmp_path):
    """40 KB hold the shading (19,200 bytes at most) but not the COG made of it besides (32,000)."""
    with tiny_disk(tmp_path / "disk", "40k") as disk:
        done = cli(small_dem, disk / "shading.tif", "--model-file", LAMBERT)
        assert done.returncode == 2 and os.listdir(disk) == []
        assert done.stderr == (f"neural-hillshade: error: Not enough space in {disk}: the shading of 160 x 120 "
                               "cells, together with the Cloud-Optimized GeoTIFF with the files it is made of, needs "
                               "up to 0.1 MB there and 0.0 MB are free. Free some space or choose a folder on another "
                               "disk.\n")


def test_the_command_line_says_it_when_its_cog_fills_the_disk(small_dem, tmp_path):
    with tiny_disk(tmp_path / "disk", "1m") as disk:
        done = cli_meanwhile("Writing the Cloud-Optimized GeoTIFF", FILL.format(path=str(disk / "other"), disk=str(disk)),
                             "--model-file", LAMBERT, small_dem, disk / "shading.tif")
        assert done.returncode == 2 and os.listdir(disk) == ["other"]
        *before, last = done.stderr.splitlines()
        assert last.startswith(f"neural-hillshade: error: Not enough space in {disk}: the Cloud-Optimized GeoTIFF "
                               "with the files it is made of needs up to 0.0 MB there and 0.0 MB are free."), last
        # Debian 13's libtiff prints its own line for each failed write, past any GDAL error handler
        assert set(before) <= {LIBTIFF_FULL_DISK}, done.stderr
