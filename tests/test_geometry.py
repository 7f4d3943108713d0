"""Exact geometry with tiny ONNX models: placement, georeference, windows, rotation."""
import numpy as np
import pytest
from osgeo import gdal

from onnx_graphs import lambert_model, save
from rasters import crop_dem, read
from shading import shade_dem_and_read

gdal.UseExceptions()


@pytest.fixture(scope="module")
def mountains(san_gabriel, tmp_path_factory):
    """A 431 x 377 piece of the San Gabriel Mountains: many 256-cell tiles, odd sizes."""
    return crop_dem(san_gabriel, tmp_path_factory.mktemp("dem") / "piece.tif", 300, 100, 431, 377)


def expected_levels(dem):
    z = read(dem)[0].astype(np.float64)
    normalised = (z - z.min()) / (z.max() - z.min())
    return np.rint(normalised * 254) + 1


@pytest.mark.parametrize("tile_size", [256, 512, None])
def test_identity_crop_puts_every_cell_where_it_belongs(mountains, models, tmp_path, tile_size):
    shading, out, *_ = shade_dem_and_read(mountains, models["identity"], tmp_path, tile_size=tile_size)
    difference = np.abs(shading - expected_levels(mountains))
    assert difference.max() <= 1 and (difference > 0).mean() < 1e-4   # float32 rounding only
    shifted = np.abs(shading[:, 1:] - expected_levels(mountains)[:, :-1])
    assert shifted.mean() > 1, "a one-cell shift would be seen"
    source = gdal.Open(mountains)
    assert out.GetGeoTransform() == source.GetGeoTransform()
    assert out.GetSpatialRef().IsSame(source.GetSpatialRef())
    assert (out.RasterXSize, out.RasterYSize) == (source.RasterXSize, source.RasterYSize)


@pytest.mark.parametrize("azimuth", [315, 352])
def test_result_does_not_depend_on_the_window_size(mountains, models, tmp_path, azimuth):
    results = [shade_dem_and_read(mountains, models["lambert"], tmp_path, f"w{window}", tile_size=256, azimuth=azimuth,
                                  window=window).levels for window in (64, 157, 1024)]
    np.testing.assert_array_equal(results[0], results[1])
    np.testing.assert_array_equal(results[0], results[2])


@pytest.mark.parametrize("azimuth", [45, 135, 225])
def test_quarter_turns_are_exact(mountains, models, tmp_path, azimuth):
    """Turning the DEM for a Lambert model lit from 315 equals a Lambert model lit from the azimuth itself."""
    turned = shade_dem_and_read(mountains, models["lambert"], tmp_path, "turned", azimuth=azimuth, tile_size=256).levels
    direct_model = save(lambert_model(azimuth=azimuth, light_azimuth=azimuth), tmp_path, "direct")
    direct = shade_dem_and_read(mountains, direct_model, tmp_path, "direct", tile_size=256).levels
    assert np.abs(turned.astype(int) - direct).max() <= 1
    identity_turned = shade_dem_and_read(mountains, models["identity"], tmp_path, "id", azimuth=azimuth,
                                         tile_size=256).levels
    identity = shade_dem_and_read(mountains, models["identity"], tmp_path, "id0", tile_size=256).levels
    np.testing.assert_array_equal(identity_turned, identity)


def test_any_angle_is_seamless(mountains, models, tmp_path):
    """At 37 degrees off the model's light every cell is interpolated twice, but no tile edge shows."""
    turned = shade_dem_and_read(mountains, models["identity"], tmp_path, "turned", azimuth=352, tile_size=256).levels
    difference = np.abs(turned.astype(int) - expected_levels(mountains))
    assert difference.mean() < 1.0 and np.percentile(difference, 99.99) <= 6
    lambert = save(lambert_model(azimuth=352, light_azimuth=352), tmp_path, "direct")
    direct = shade_dem_and_read(mountains, lambert, tmp_path, "direct", tile_size=256).levels
    turned = shade_dem_and_read(mountains, save(lambert_model(), tmp_path, "l315"), tmp_path, "lt", azimuth=352,
                                tile_size=256).levels
    assert np.corrcoef(turned.ravel(), direct.ravel())[0, 1] > 0.97
