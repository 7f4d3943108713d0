"""The command `neural-hillshade` run as a user's shell runs it, and what its output and failures must be."""
import os
import subprocess
import sys

import numpy as np
from osgeo import gdal
from osgeo_utils.samples.validate_cloud_optimized_geotiff import validate

gdal.UseExceptions()

COMMAND = os.path.join(os.path.dirname(sys.executable), "neural-hillshade")


def cli(*args, cwd=None, **popen):
    """Run the installed command; returns the finished process (text stdout and stderr)."""
    return subprocess.run([COMMAND, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=300, **popen)


def assert_same_shading(cog, reference):
    """`cog` is a valid Cloud-Optimized GeoTIFF with overviews and holds, at full resolution, the pixels,
    georeference, nodata and metadata of the core's GeoTIFF `reference`."""
    warnings, errors, _ = validate(str(cog), full_check=True)
    assert errors == [] and warnings == []
    ours, theirs = gdal.Open(str(cog)), gdal.Open(str(reference))
    assert ours.GetMetadata("IMAGE_STRUCTURE")["LAYOUT"] == "COG"
    assert ours.GetMetadata("IMAGE_STRUCTURE")["COMPRESSION"] == "DEFLATE"
    band = ours.GetRasterBand(1)
    if max(ours.RasterXSize, ours.RasterYSize) > 512:   # more than one 512-cell tile: overviews down to one
        assert band.GetOverviewCount() >= 1 and abs(band.GetOverview(0).XSize - ours.RasterXSize / 2) <= 1
        smallest = band.GetOverview(band.GetOverviewCount() - 1)
        assert max(smallest.XSize, smallest.YSize) <= 512
    else:
        assert band.GetOverviewCount() == 0
    np.testing.assert_array_equal(ours.ReadAsArray(), theirs.ReadAsArray())
    assert ours.GetGeoTransform() == theirs.GetGeoTransform()
    assert ours.GetSpatialRef().IsSame(theirs.GetSpatialRef())
    assert ours.GetMetadata() == theirs.GetMetadata()
    assert band.GetNoDataValue() == theirs.GetRasterBand(1).GetNoDataValue() == 0
    assert band.GetDescription() == theirs.GetRasterBand(1).GetDescription()


def bad(args, message, out_dir, cwd=None):
    """A bad input: one line on stderr naming it, exit status 2, no output."""
    done = cli(*args, cwd=cwd)
    assert done.returncode == 2, (done.stdout, done.stderr)
    assert done.stderr.count("\n") == 1 and done.stderr.startswith("neural-hillshade: error: ")
    assert message in done.stderr, done.stderr
    assert "Traceback" not in done.stdout + done.stderr
    assert not (out_dir / "out.tif").exists()


def cli_meanwhile(when, action, *args):
    """Run the command in a process of its own where `action` (a line of Python) runs when the log prints a
    line that starts with `when`: what another program or the network does in the middle of a run."""
    code = "\n".join(("import contextlib, os, shutil, sys", "from neural_hillshade_cli import main",
                      "log = main.TerminalReport.info", "def info(self, message):", "    log(self, message)",
                      f"    if message.startswith({when!r}):", f"        {action}", "main.TerminalReport.info = info",
                      "sys.exit(main.main(sys.argv[1:]))"))
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True, timeout=300)
