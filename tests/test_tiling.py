import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from relief_shading_plugin.core import ShadeOptions, ShadingError, TileGeometry, normalise_elevation, reflect
from relief_shading_plugin.core.lattice import (SAMPLING_MARGIN, choose_tiles, computed_cells, lattice_polygon,
                                                tiles_for_window)
from relief_shading_plugin.core.model import load_model
from relief_shading_plugin.core.rotation import Rotation
from relief_shading_plugin.core.windows import Window, windows


@st.composite
def geometries(draw):
    input_size = 32 * draw(st.integers(1, 40))
    output_size = input_size - 2 * draw(st.integers(0, (input_size - 2) // 2))
    return TileGeometry(input_size, output_size, draw(st.integers(0, output_size // 2)))


@given(geometries(), st.integers(-5000, 5000), st.integers(1, 3000))
def test_blending_weights_sum_to_one_everywhere(tiles, start, length):
    total = np.zeros(length)
    for k in tiles.tiles_covering(start, start + length):
        first = k * tiles.step
        lo, hi = max(first, start), min(first + tiles.output_size, start + length)
        assert lo < hi, "every listed tile touches the range"
        total[lo - start:hi - start] += tiles.ramp()[lo - first:hi - first]
    np.testing.assert_allclose(total, 1.0, atol=1e-6)


@given(st.integers(1, 50), st.integers(0, 200))
def test_reflect_matches_numpy_reflect_padding(size, pad):
    values = np.arange(size) * 10
    indices = reflect(np.arange(-pad, size + pad), size)
    np.testing.assert_array_equal(values[indices], np.pad(values, pad, mode="reflect" if size > 1 else "edge"))


def test_paper_tiles():
    tiles = TileGeometry(256, 156, 20)
    assert (tiles.border, tiles.step) == (50, 136)
    assert tiles.crop(np.zeros((1, 1, 256, 256))).shape == (1, 1, 156, 156)
    assert tiles.resized(1024).output_size == 924


@pytest.mark.parametrize("args, message", [((250, 150), "multiple of 32"), ((256, 157), "centre"),
                                           ((256, 156, 79), "BLEND")])
def test_bad_tile_geometry(args, message):
    with pytest.raises(ShadingError, match=message):
        TileGeometry(*args)


def test_normalisation_uses_the_given_range_and_survives_a_flat_raster():
    z = np.array([100.0, 150.0, 200.0])
    np.testing.assert_allclose(normalise_elevation(z, 100, 200, 0, 0.2), [0, 0.1, 0.2], atol=1e-7)
    np.testing.assert_array_equal(normalise_elevation(z, 150, 150, 0.2, 0.4), np.float32(0.3))


@pytest.mark.parametrize("size, azimuth", [(5000, 315), (5000, 352), (3000, 100), (1000, 315)])
def test_default_large_tiles_are_chosen_for_the_fewest_computed_cells(models, size, azimuth):
    options = ShadeOptions(azimuth=azimuth)
    info = load_model(models["identity"]).info
    rotation = Rotation(azimuth - info.light_azimuth, size, size, margin=options.blend + SAMPLING_MARGIN)
    chosen = choose_tiles(info, options, rotation, size, size)
    raster = lattice_polygon(rotation, Window(0, 0, size, size))
    needed = {tile for window in windows(size, size, options.window)
              for tile in tiles_for_window(chosen, lattice_polygon(rotation, window))}
    assert needed == set(tiles_for_window(chosen, raster)), "the cost counts the tiles the windows shade"
    fixed = computed_cells(TileGeometry(256, 156).resized(1024), raster)
    assert computed_cells(chosen, raster) <= fixed
    if size == 5000 and azimuth == 315:
        assert chosen.input_size == 960 and computed_cells(chosen, raster) < 0.9 * fixed
    if size == 1000:
        assert len(needed) == 1, "a small raster is one tile"


def test_a_tile_size_given_is_kept(models):
    info = load_model(models["identity"]).info
    rotation = Rotation(0, 5000, 5000, margin=22)
    assert choose_tiles(info, ShadeOptions(tile_size=512), rotation, 5000, 5000).input_size == 512
    with pytest.raises(ShadingError, match="multiple of 32"):
        choose_tiles(info, ShadeOptions(tile_size=500), rotation, 5000, 5000)
