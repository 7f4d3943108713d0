"""Cell sizes on the ground, resampling, and output in the input's CRS and extent."""
import os

import numpy as np
import pytest
from osgeo import gdal

from rasters import bounds, dem
from relief_shading_plugin.core.grid import ground_cells
from shading import LAMBERT, shade_dem_and_read

gdal.UseExceptions()


def test_geographic_cells_are_measured_on_the_ellipsoid():
    cells = ground_cells(gdal.Open(dem("dallas_flat_lowland_3arcsec")))
    assert cells.crs_kind == "geographic"
    # 3 arc seconds at 32.8 N: 92.4 m north-south, 92.4 * cos(32.8) = 77.9 m east-west
    assert cells.y_m == pytest.approx(92.4, abs=0.3) and cells.x_m == pytest.approx(77.9, abs=0.5)


def test_geographic_dem_is_shaded_on_square_ground_cells_in_its_own_crs_and_extent(tmp_path):
    source = gdal.Open(dem("kattegat_coast_lowland_3arcsec"))
    shading, out, result, _ = shade_dem_and_read(dem("kattegat_coast_lowland_3arcsec"), LAMBERT, tmp_path)
    assert out.GetSpatialRef().IsSame(source.GetSpatialRef())
    np.testing.assert_allclose(bounds(out), bounds(source), atol=1e-9)
    x0, dx, _, y0, _, dy = out.GetGeoTransform()
    east_m = dx * 111320 * np.cos(np.radians(y0 - out.RasterYSize * -dy / 2))
    assert east_m == pytest.approx(-dy * 111320, rel=0.02), "cells square on the ground"
    assert out.RasterXSize == source.RasterXSize and out.RasterYSize > source.RasterYSize   # the finer side kept


def test_cell_size_resamples_and_generalises(san_gabriel, tmp_path):
    shading, out, result, report = shade_dem_and_read(san_gabriel, LAMBERT, tmp_path, cell_size=90)
    source = gdal.Open(san_gabriel)
    assert (out.RasterXSize, out.RasterYSize) == (399, 214)
    np.testing.assert_allclose(bounds(out), bounds(source))
    assert result.cell_size_m == pytest.approx(90, rel=0.01)
    assert any("shading on 399 x 214 cells of 90" in line for line in report.infos)


def test_no_crs_is_shaded_with_a_warning(tmp_path):
    shading, out, _, report = shade_dem_and_read(dem("maunga_whau_tiny_nocrs_10m"), LAMBERT, tmp_path)
    assert (out.RasterXSize, out.RasterYSize) == (87, 61) and shading.min() >= 1
    assert any("no coordinate reference system" in w and "cannot be checked" in w for w in report.warnings)


def test_far_from_the_training_cell_size_warns(san_gabriel, tmp_path):
    report = shade_dem_and_read(san_gabriel, LAMBERT, tmp_path, cell_size=400).report
    assert any("more than 10 times coarser" in w for w in report.warnings)


def test_nodata_is_filled_for_shading_and_restored(tmp_path):
    volcano = dem("mount_st_helens_volcano_30m")
    shading, out, _, report = shade_dem_and_read(volcano, LAMBERT, tmp_path)
    source = gdal.Open(volcano)   # kept: GDAL 3.6 bands do not keep their dataset alive
    valid = source.GetRasterBand(1).GetMaskBand().ReadAsArray() > 0
    assert out.GetRasterBand(1).GetNoDataValue() == 0
    np.testing.assert_array_equal(shading > 0, valid)
    assert any("nodata cells filled" in line for line in report.infos)
    # no dark or bright rim along the nodata corners: cells beside holes shade like the rest
    rim = valid & ~np.pad(valid, 1, mode="edge")[2:, 1:-1]
    assert abs(shading[rim].mean() - shading[valid].mean()) < 25


def test_output_is_a_tiled_compressed_8_bit_geotiff_with_attribution(san_gabriel, tmp_path):
    shading, out, _, _ = shade_dem_and_read(san_gabriel, LAMBERT, tmp_path)
    band = out.GetRasterBand(1)
    assert band.DataType == gdal.GDT_Byte and band.GetBlockSize()[0] < out.RasterXSize
    assert out.GetMetadata("IMAGE_STRUCTURE")["COMPRESSION"] == "DEFLATE"
    assert out.GetMetadataItem("TIFFTAG_COPYRIGHT") == "Neural Hillshade project"
    assert 1 <= shading.min() and shading.max() <= 255
    umask = os.umask(0)
    os.umask(umask)
    assert os.stat(tmp_path / "out.tif").st_mode & 0o777 == 0o666 & ~umask   # readable like any new file


def test_adjacent_dems_match_when_they_share_z_min_and_z_max(san_gabriel, tmp_path):
    """The whole DEM's range on its eastern half gives the tones of the whole; the half's own range does not."""
    from rasters import crop_dem
    east = crop_dem(san_gabriel, tmp_path / "east.tif", 597, 0, 600, 643)
    whole = shade_dem_and_read(san_gabriel, LAMBERT, tmp_path).levels.astype(int)

    def east_half(**options):
        half = shade_dem_and_read(east, LAMBERT, tmp_path, "half", **options).levels
        return half[:, 1:-1].astype(int)   # the cut edges see mirrored context

    shared = east_half(z_min=315.0, z_max=2295.0)
    assert np.abs(shared - whole[:, 598:-1]).max() <= 1
    assert np.abs(east_half() - whole[:, 598:-1]).mean() > 3
