"""A full disk: one line naming the folder and the space the output needs, in the core, in QGIS and on
the command line, before the work where the size is known and when the disk fills during it; nothing
left behind. Real full disks are small tmpfs mounts (root only); the core check also by a fake disk."""
import contextlib
import os
import shutil
import subprocess

import pytest
from qgis.core import QgsProcessingException

from rasters import crop_dem, dem
from relief_shading_plugin.core import Report, ShadeOptions, ShadingError, raster_io, shade_dem
from test_cli import cli
from test_processing import provider, run  # noqa: F401 (the registered provider, processing.run)

LAMBERT = "models/analytic_lambert.onnx"
NOT_ENOUGH = r"Not enough space in {folder}: the shading of 160 x 120 cells needs up to 0\.0 MB there"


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


def test_the_core_refuses_before_the_work_when_the_space_is_short(small_dem, tmp_path, monkeypatch):
    folder = tmp_path / "out"
    folder.mkdir()
    real = shutil.disk_usage
    monkeypatch.setattr(raster_io.shutil, "disk_usage", lambda path: real(path)._replace(free=19199)
                        if os.path.samefile(path, folder) else real(path))
    with pytest.raises(ShadingError, match=NOT_ENOUGH.format(folder=folder) + r" and 0\.0 MB are free"):
        shade_dem(small_dem, str(folder / "shading.tif"), LAMBERT)
    assert os.listdir(folder) == []
    monkeypatch.setattr(raster_io.shutil, "disk_usage", lambda path: real(path)._replace(free=19200))
    shade_dem(small_dem, str(folder / "shading.tif"), LAMBERT)   # just enough
    assert os.listdir(folder) == ["shading.tif"]


def test_a_disk_that_fills_during_the_run_gets_the_same_line(small_dem, tmp_path):
    with tiny_disk(tmp_path / "disk", "1m") as disk:
        with pytest.raises(ShadingError, match=NOT_ENOUGH.format(folder=disk)):
            shade_dem(small_dem, str(disk / "shading.tif"), LAMBERT, ShadeOptions(), FillsTheDisk(disk))
        assert os.listdir(disk) == ["other program"]


def test_qgis_says_it_in_one_line(provider, small_dem, tmp_path):  # noqa: F811
    with tiny_disk(tmp_path / "disk", "16k") as disk:
        with pytest.raises(QgsProcessingException) as refused:
            run({"INPUT": small_dem, "MODEL_FILE": LAMBERT, "OUTPUT": str(disk / "shading.tif")})
        assert "\n" not in str(refused.value) and os.listdir(disk) == []
        assert refused.match(NOT_ENOUGH.format(folder=disk))


def test_the_command_line_says_it_in_one_line(small_dem, tmp_path):
    with tiny_disk(tmp_path / "disk", "16k") as disk:
        done = cli(small_dem, disk / "shading.tif", "--model-file", LAMBERT)
        assert done.returncode == 2 and os.listdir(disk) == []
        last = done.stderr.strip().splitlines()[-1]
        assert last.startswith("neural-hillshade: error: Not enough space in ") and "MB are free" in last
        assert "ERROR" not in done.stderr and "Traceback" not in done.stderr
