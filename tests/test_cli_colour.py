"""`neural-hillshade colour`: the colour relief as an RGBA Cloud-Optimized GeoTIFF, the pixels of
qgis_process's neuralhillshade:colour, the same on a cluster of two workers as in one process, its
overviews the means of the colours with data, and bad colour input in one sentence."""
import os

import numpy as np
import pytest
from osgeo import gdal
from osgeo_utils.samples.validate_cloud_optimized_geotiff import validate

from command_line import bad, cli
from neural_hillshade_cli import tiff
from qgis_run import shade as qgis_shade
from rasters import dem, overview_cells, rgba_levels, under_cells
from relief_shading_plugin.core import ShadeOptions, colour_dem, shade_dem
from shading import LAMBERT

gdal.UseExceptions()

# the samples' tags of a TIFF's IFD: bits, photometric, samples per pixel, planar configuration, extra
# samples (unassociated alpha), sample format
SAMPLE_TAGS = (258, 262, 277, 284, 338, 339)


def assert_rgba_cog(path, reference):
    """`path` is a valid COG in RGBA as GDAL's COG driver writes one from `reference` (an RGBA GeoTIFF of the
    core), with its pixels, georeference and metadata, and overviews down to 512 cells."""
    assert validate(str(path), full_check=True)[:2] == ([], [])
    ours, theirs = gdal.Open(str(path)), gdal.Open(str(reference))
    assert ours.GetMetadata("IMAGE_STRUCTURE")["LAYOUT"] == "COG"
    info = gdal.Info(str(path), format="json")
    assert [band["colorInterpretation"] for band in info["bands"]] == ["Red", "Green", "Blue", "Alpha"]
    assert all(band["mask"]["flags"] == ["PER_DATASET", "ALPHA"] for band in info["bands"][:3])
    overviews = [len(band.get("overviews", [])) for band in info["bands"]]
    assert len(set(overviews)) == 1 and (overviews[0] > 0) == (max(ours.RasterXSize, ours.RasterYSize) > 512)
    np.testing.assert_array_equal(ours.ReadAsArray(), theirs.ReadAsArray())
    assert ours.GetGeoTransform() == theirs.GetGeoTransform() and ours.GetSpatialRef().IsSame(theirs.GetSpatialRef())
    assert ours.GetMetadata() == theirs.GetMetadata() and ours.GetMetadataItem("NEURAL_HILLSHADE_COLOURS")
    drivers = gdal.Translate(str(path) + ".driver.tif", theirs, format="COG",
                             creationOptions=["COMPRESS=DEFLATE", "PREDICTOR=YES", "BLOCKSIZE=256"]).GetDescription()
    for ifd, gdals in zip(tiff.read_ifds(str(path)), tiff.read_ifds(drivers)):   # each level's samples
        assert {tag: ifd.get(tag) for tag in SAMPLE_TAGS} == {tag: gdals.get(tag) for tag in SAMPLE_TAGS}
    os.remove(drivers)


@pytest.fixture(scope="module")
def st_helens():
    """Mount St Helens (SRTM 30 m): 327 x 468 cells, without data in its corners."""
    return dem("mount_st_helens_volcano_30m")


def test_the_same_pixels_as_qgis_process(st_helens, installed, tmp_path, out_dir):
    """The shipped network, a turned light, a tone control, a table and an elevation range, both ways."""
    reference = str(tmp_path / "qgis.tif")
    qgis_shade({"INPUT": st_helens, "AZIMUTH": 290, "CONTRAST": 1.2, "COLOURS": "hypsometric", "Z_MIN": 500,
                "Z_MAX": 2500, "OUTPUT": reference}, *installed, algorithm="colour")
    done = cli("colour", "--azimuth", "290", "--contrast", "1.2", "--colours", "hypsometric", "--z-min", "500",
               "--z-max", "2500", st_helens, out_dir / "out.tif")
    assert done.returncode == 0 and done.stderr == "", done.stderr
    assert_rgba_cog(out_dir / "out.tif", reference)
    alpha = rgba_levels(out_dir / "out.tif")[0][3]
    assert 1000 < (alpha == 0).sum() and set(np.unique(alpha)) == {0, 255}   # the corners without data, clear


@pytest.fixture(scope="module")
def one_process(terrain, tmp_path_factory):
    """(the core's colour relief of the terrain, with holes; the command's COG of it in one process)."""
    folder = tmp_path_factory.mktemp("one_process")
    core = colour_dem(terrain, str(folder / "core.tif"), "swiss", LAMBERT, ShadeOptions(tile_size=256)).path
    done = cli("colour", "--model-file", LAMBERT, "--tile-size", "256", terrain, folder / "relief.tif")
    assert done.returncode == 0, done.stderr
    return core, folder / "relief.tif"


def test_one_process_writes_the_cores_colours_with_overviews_of_the_colours_with_data(one_process):
    core, relief = one_process
    assert_rgba_cog(relief, core)
    every = rgba_levels(relief)
    data = every[0][3] > 0
    assert len(every) == 3
    for level, pixels in enumerate(every[1:], 1):
        np.testing.assert_array_equal(pixels, overview_cells(every[0], level, data), err_msg=f"level {level}")
        counts = under_cells(data, level)
        edge = (counts > 0) & (counts < 4 ** level)
        assert edge.sum() > 100 and (pixels[3][edge] == 255).all(), "cells at the edge of no data: opaque"


@pytest.mark.parametrize("blocks", [["--block-size", "700"], []], ids=["blocks-of-700", "along-the-lattice"])
def test_two_workers_give_the_pixels_of_one_process(cluster, terrain, one_process, tmp_path, blocks):
    """Blocks off the COG's tiles (the squares make those tiles), one of them without data, or two along
    the tile lattice: every level as one process writes it."""
    output = tmp_path / "out" / "relief.tif"
    output.parent.mkdir()
    done = cli("colour", "--model-file", LAMBERT, "--tile-size", "256", "--scheduler", cluster.address, *blocks,
               terrain, output)
    assert done.returncode == 0, done.stderr
    assert "on 2 workers" in done.stdout and ("without data left empty" in done.stdout) == bool(blocks)
    assert_rgba_cog(output, one_process[0])
    for ours, theirs in zip(rgba_levels(output), rgba_levels(one_process[1]), strict=True):
        np.testing.assert_array_equal(ours, theirs)
    assert os.listdir(output.parent) == ["relief.tif"], "the blocks are gone"


def test_a_shading_given_is_coloured_as_the_core_colours_it(st_helens, tmp_path, out_dir):
    shading = shade_dem(st_helens, str(tmp_path / "shading.tif"), LAMBERT).path
    reference = colour_dem(st_helens, str(tmp_path / "core.tif"), "swiss", shading=shading).path
    bad(["colour", "--shading", shading, st_helens, shading], f"The output {shading} is the shading {shading}",
        out_dir)
    bad(["colour", "--shading", shading, "--workers", "2", st_helens, out_dir / "out.tif"],
        "--shading is coloured in this process: leave out --workers and --scheduler", out_dir)
    done = cli("colour", "--shading", shading, st_helens, out_dir / "out.tif")
    assert done.returncode == 0, done.stderr
    assert "Model:" not in done.stdout, "a shading given needs no model"
    assert_rgba_cog(out_dir / "out.tif", reference)


ROW_RULE = ("each row is grey, elevation, red, green, blue: grey and elevation from 0 to 1, colours from 0 to 255 "
            "(or water, red, green, blue).")


@pytest.mark.parametrize("case", ["unknown name", "a row that does not parse", "z-min above z-max",
                                  "z-min at z-max"])
def test_bad_colour_input_ends_in_one_sentence(st_helens, tmp_path, out_dir, case):
    table = tmp_path / "table.csv"
    table.write_text("0, 0, 10, 20, 30\n0.5, high, 10, 20, 30\n")
    options, sentence = {
        "unknown name": (["--colours", "nonesuch"], "--colours nonesuch is neither a shipped colour table (grey, "
                         "hypsometric, swiss) nor a file: give one of those names, or a PNG or CSV file of your own."),
        "a row that does not parse": (["--colours", table], f"Line 2 of --colours {table} does not parse (0.5, high, "
                                      f"10, 20, 30): {ROW_RULE}"),
        "z-min above z-max": (["--z-min", "1500", "--z-max", "1000"], "--z-min (1500.0) must be smaller than --z-max "
                              "(1000.0); leave both empty to use the raster's own elevation range."),
        "z-min at z-max": (["--z-min", "900", "--z-max", "900"], "--z-min (900.0) must be smaller than --z-max"),
    }[case]
    bad(["colour", "--model-file", LAMBERT, *options, st_helens, out_dir / "out.tif"], sentence, out_dir)


def test_help_speaks_of_colours_and_the_shading_s_help_of_the_subcommand():
    done = cli("colour", "--help")
    assert done.returncode == 0 and done.stderr == ""
    for words in ("colour relief", "RGBA", "Normal blend mode", "--shading", "--colours", "hypsometric", "--azimuth",
                  "--workers", "bottom of the colour table", "exit status"):
        assert words in done.stdout, words
    assert "neural-hillshade colour dem.tif relief.tif" in cli("--help").stdout
