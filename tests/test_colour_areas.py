"""The colour relief in the core, as the command line and its cluster will call it: areas of a plan, each
shaded and coloured on its own (shade_area with a Colouring), give the whole run's cells, on a DEM with
holes; the run's own shading, given as SHADING, gives the run's colours."""
import numpy as np
from osgeo import gdal

from rasters import read
from relief_shading_plugin.core import (Colouring, Report, ShadeOptions, Window, colour_dem, load_colour_table,
                                        load_model, plan_run, shade_area, shade_dem)
from shading import LAMBERT

gdal.UseExceptions()

OPTIONS = ShadeOptions(tile_size=256, cell_size=20)   # resampled: the elevations of the colours come from the VRT


def test_areas_coloured_apart_give_the_whole_run(terrain, tmp_path):
    whole = colour_dem(terrain, str(tmp_path / "whole.tif"), "swiss", LAMBERT, OPTIONS)
    plan = plan_run(terrain, str(tmp_path / "out.tif"), LAMBERT, OPTIONS, Report(), str(tmp_path))
    colouring, model = Colouring(load_colour_table("swiss"), plan.z_range), load_model(plan.model_path)
    expected = gdal.Open(whole.path).ReadAsArray()
    half = plan.area.width // 2
    for index, area in enumerate((Window(0, 0, plan.area.height, half),
                                  Window(0, half, plan.area.height, plan.area.width - half))):
        path, _ = shade_area(plan, model, area, str(tmp_path / f"area{index}.tif"), colouring=colouring)
        part = gdal.Open(path).ReadAsArray()
        np.testing.assert_array_equal(part, expected[:, :, area.col:area.col + area.width])
    assert (expected[3] == 0).sum() > 10000 and whole.z_range == plan.z_range   # the holes, clear


def test_the_runs_own_shading_given_gives_its_colours(terrain, tmp_path):
    shading = shade_dem(terrain, str(tmp_path / "shading.tif"), LAMBERT, OPTIONS).path
    whole = colour_dem(terrain, str(tmp_path / "whole.tif"), "hypsometric", LAMBERT, OPTIONS)
    given = colour_dem(terrain, str(tmp_path / "given.tif"), "hypsometric", options=OPTIONS, shading=shading)
    assert given.z_range == whole.z_range and given.shading is None and whole.shading.path == whole.path
    difference = np.abs(read(given.path)[1].ReadAsArray().astype(int) - read(whole.path)[1].ReadAsArray())
    assert difference.max() <= 1 and difference.mean() < 0.01   # the DEM warped onto the grid as it was resampled
