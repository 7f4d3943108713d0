"""The automatic relative elevation range: slopes as the network learnt them, lowlands soft, sheets that match."""
import numpy as np
import pytest
from osgeo import gdal

from quality import gdaldem_std
from rasters import crop_dem, dem, read
from recorder import Recorder
from relief_shading_plugin.core import ShadeOptions, shade_dem
from relief_shading_plugin.core.model import load_model, shipped_models
from relief_shading_plugin.core.normalise import automatic_k_range, normalise_elevation

gdal.UseExceptions()

NETWORK = shipped_models()["neural_swisstopo_smr100"]


def test_the_training_terrain_gets_the_training_range():
    """Terrain of the training relief on training cells spans K 0-1, as in training."""
    k_min, k_max, rate = automatic_k_range((559.5, 2005.5), 10.0, 1446.0, 10.0)
    assert (k_min, k_max) == (0.0, 1.0) and rate == pytest.approx(1 / 1446.0)


def test_coarser_cells_see_gentler_slopes_exaggerated_by_the_cube_root():
    _, _, fine = automatic_k_range((0.0, 300.0), 10.0, 1500.0, 10.0)
    _, _, coarse = automatic_k_range((0.0, 300.0), 90.0, 1500.0, 10.0)
    # true slopes would need 1/9 of the rate; the exaggeration is 9 ** (1/3)
    assert coarse / fine == pytest.approx(9 ** (1 / 3) / 9)


def test_every_sheet_of_one_dem_maps_an_elevation_to_the_same_k():
    """Elevation above sea level sets K, so that two sheets agree cell by cell."""
    z = np.array([[400.0, 900.0], [1300.0, 1800.0]])
    ks = []
    for sheet in (z, z[1:], z[:, :1]):
        k_min, k_max, rate = automatic_k_range((sheet.min(), sheet.max()), 30.0, 1500.0, 10.0)
        ks.append(normalise_elevation(z, sheet.min(), sheet.max(), k_min, k_max))
        np.testing.assert_allclose(ks[-1], z * rate, rtol=1e-6)


def test_high_terrain_is_lowered_to_fit_and_a_given_k_anchors_the_range():
    k_min, k_max, _ = automatic_k_range((3000.0, 4000.0), 10.0, 1500.0, 10.0)
    assert (k_min, k_max) == pytest.approx((1 / 3, 1.0))   # 1000 m of relief, the top at 1
    assert automatic_k_range((0.0, 3000.0), 10.0, 1500.0, 10.0)[:2] == (0.0, 1.0)   # steeper: compressed
    assert automatic_k_range((100.0, 400.0), 10.0, 1500.0, 10.0, k_min=0.5)[:2] == pytest.approx((0.5, 0.7))
    assert automatic_k_range((100.0, 400.0), 10.0, 1500.0, 10.0, k_max=0.5)[:2] == pytest.approx((0.3, 0.5))
    assert automatic_k_range((-6.0, 100.0), 10.0, 1500.0, 10.0)[0] == 0.0   # below sea level: from 0


def test_the_shipped_network_names_its_training_relief():
    assert load_model(NETWORK).info.training_relief_m > 1000


@pytest.mark.parametrize("name, low, high", [("dallas_flat_lowland_3arcsec", 0.3, 5.0),
                                             ("san_gabriel_mountains_30m", 0.7, 3.0)])
def test_lowlands_shade_softly_and_mountains_keep_their_contrast(tmp_path, name, low, high):
    """Defaults: contrast near a plain hillshade's, where K 0-1 gave the Dallas lowland 14 times its std."""
    source, output, log = dem(name), str(tmp_path / "shading.tif"), Recorder()
    result = shade_dem(source, output, NETWORK, report=log)
    values = read(output)[0]
    ratio = values[values > 0].std() / gdaldem_std(source, tmp_path)
    assert low <= ratio <= high
    chosen = [line for line in log.infos if line.startswith("Relative elevation range K")]
    assert chosen and "chosen from the terrain" in chosen[0] and "exaggerated" in chosen[0]
    assert result.k_range[1] - result.k_range[0] < (0.05 if name.startswith("dallas") else 1.0)


def test_separate_sheets_match_the_whole_dem(san_gabriel, tmp_path):
    whole = str(tmp_path / "whole.tif")
    shade_dem(san_gabriel, whole, NETWORK)
    everything = read(whole)[0].astype(float)
    for col, row, width, height in ((0, 343, 400, 300), (700, 0, 400, 300), (400, 150, 400, 300)):
        crop = crop_dem(san_gabriel, tmp_path / "crop.tif", col, row, width, height)
        shade_dem(crop, str(tmp_path / "alone.tif"), NETWORK)
        alone = read(tmp_path / "alone.tif")[0].astype(float)
        same = everything[row:row + height, col:col + width]
        assert np.abs(alone - same)[30:-30, 30:-30].mean() <= 6.0   # grey levels (K 0-1 per sheet: 9-14)


def test_explicit_k_range_is_kept(san_gabriel, tmp_path):
    result = shade_dem(san_gabriel, str(tmp_path / "out.tif"), NETWORK, ShadeOptions(k_min=0.1, k_max=0.6))
    assert result.k_range == (0.1, 0.6)
    assert gdal.Open(str(tmp_path / "out.tif")).GetMetadataItem("NEURAL_HILLSHADE_K_RANGE") == "0.1 0.6"


def test_a_model_without_training_relief_keeps_its_own_k_range(san_gabriel, tmp_path, models):
    result = shade_dem(san_gabriel, str(tmp_path / "out.tif"), models["lambert"])
    assert result.k_range == (0.0, 1.0)
