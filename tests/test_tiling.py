from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from relief_shading_plugin.core import ShadeOptions, ShadingError, TileGeometry, normalise_elevation, reflect
from relief_shading_plugin.core.model import load_model
from relief_shading_plugin.core.normalise import check_k_range
from relief_shading_plugin.core.rotation import Rotation
from relief_shading_plugin.core.tiling import (EXTENT_CONTEXT, SAMPLING_MARGIN, choose_tiles, computed_cells,
                                               lattice_polygon, pooling_blend, tiles_for_window)
from relief_shading_plugin.core.windows import Window, cut, windows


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
    ramp = tiles.ramp()   # linear ramps through the blend zone's cell centres, the same at both ends
    assert np.all((ramp > 0) & (ramp <= 1)) and np.allclose(ramp, ramp[::-1], rtol=0, atol=1e-6)
    if tiles.blend:
        assert ramp[0] == pytest.approx(0.5 / tiles.blend)


@given(st.integers(1, 50), st.integers(0, 200))
def test_reflect_matches_numpy_reflect_padding(size, pad):
    values = np.arange(size) * 10
    indices = reflect(np.arange(-pad, size + pad), size)
    np.testing.assert_array_equal(values[indices], np.pad(values, pad, mode="reflect" if size > 1 else "edge"))


def test_reflect_mirrors_fractional_positions_about_the_edge_cells():
    np.testing.assert_allclose(reflect(np.array([-1.25, -0.5, 0.5, 3.5, 4.5, 5.25]), 5), [1.25, 0.5, 0.5, 3.5, 3.5, 2.75])


def test_paper_tiles():
    tiles = TileGeometry(256, 156, 20)
    assert (tiles.border, tiles.step) == (50, 136)
    assert tiles.crop(np.zeros((1, 1, 256, 256))).shape == (1, 1, 156, 156)
    assert tiles.resized(1024) == TileGeometry(1024, 924, 20)
    assert TileGeometry(256, 156, 10).resized(512) == TileGeometry(512, 412, 10), "the same blend"


@pytest.mark.parametrize("args, message", [((250, 150), "multiple of 32"), ((256, 157), "centre"),
                                           ((256, 258), "centre"), ((256, 0, 0), "centre"),
                                           ((256, 156, 79), r"BLEND \(79\) must be between 0 and half the output "
                                                            r"tile \(78 cells\)"), ((256, 156, -1), "BLEND")])
def test_bad_tile_geometry(args, message):
    with pytest.raises(ShadingError, match=message):
        TileGeometry(*args)


def test_normalisation_uses_the_given_range_and_survives_a_flat_raster():
    z = np.array([100.0, 150.0, 200.0])
    np.testing.assert_allclose(normalise_elevation(z, 100, 200, 0, 0.2), [0, 0.1, 0.2], atol=1e-7)
    np.testing.assert_array_equal(normalise_elevation(z, 150, 150, 0.2, 0.4), np.float32(0.3))
    np.testing.assert_allclose(normalise_elevation(z, 100, 300), [0, 0.25, 0.5], atol=1e-7)   # to 0 - 1 by default


@pytest.mark.parametrize("k_min, k_max", [(1.2, 0.9), (-0.2, 0.5), (0.2, 1.01)])
def test_a_k_range_beyond_0_to_1_is_refused(k_min, k_max):
    with pytest.raises(ShadingError, match=r"must lie between 0 and 1"):
        check_k_range(k_min, k_max)


@pytest.mark.parametrize("size, azimuth", [(5000, 315), (5000, 352), (3000, 100), (1000, 315)])
def test_default_large_tiles_are_chosen_for_the_fewest_computed_cells(models, size, azimuth):
    options = ShadeOptions(azimuth=azimuth)
    info = load_model(models["identity"]).info
    rotation = Rotation(azimuth - info.light_azimuth, size, size,
                        margin=pooling_blend(info, options.blend) + SAMPLING_MARGIN)
    chosen = choose_tiles(info, options, rotation, Window(0, 0, size, size))
    raster = lattice_polygon(rotation, Window(0, 0, size, size))
    needed = {tile for window in windows(size, size, options.window)
              for tile in tiles_for_window(chosen, lattice_polygon(rotation, window))}
    assert needed == set(tiles_for_window(chosen, raster)), "the cost counts the tiles the windows shade"
    fixed = computed_cells(TileGeometry(256, 156).resized(1024), raster)
    assert computed_cells(chosen, raster) <= fixed
    if size == 5000 and azimuth == 315:
        assert chosen.input_size == 1152 and computed_cells(chosen, raster) < 0.9 * fixed
    if size == 1000:
        assert len(needed) == 1, "a small raster is one tile"


@pytest.mark.parametrize("azimuth", [315, 352])
def test_a_canvas_sized_area_costs_the_same_few_tiles_wherever_it_lies(models, azimuth):
    """The lattice is anchored at the area shaded and its tiles fitted to it: a 700 x 1000 view unturned
    is one tile of about 928 x 1216 cells wherever it lies (a square tile: 1216 x 1216; anchored at the
    raster's corner, it needed up to four 1280-cell tiles: 6.5 million cells); turned, as many tiles
    wherever it lies, never more cells than square ones nor than on the raster's lattice."""
    options = ShadeOptions(azimuth=azimuth)
    info = load_model(models["identity"]).info
    angle = azimuth - info.light_azimuth
    margin = pooling_blend(info, options.blend) + SAMPLING_MARGIN + EXTENT_CONTEXT
    whole = Rotation(angle, 5000, 5000, margin=margin)
    on_raster = choose_tiles(info, options, whole, Window(0, 0, 5000, 5000))
    counts, shapes = set(), set()
    for row, col in [(2000, 2000), (1937, 3011), (0, 4000), (4300, 17)]:
        area = Window(row, col, 700, 1000)
        rotation = Rotation(angle, 5000, 5000, margin=margin, area=area)
        chosen, square = (choose_tiles(info, options, rotation, area, fitted) for fitted in (True, False))
        polygon = lattice_polygon(rotation, area)
        needed = {tile for window in cut(area, options.window)
                  for tile in tiles_for_window(chosen, lattice_polygon(rotation, window))}
        assert computed_cells(chosen, polygon) == len(needed) * chosen.cells
        assert computed_cells(chosen, polygon) <= computed_cells(square, polygon)
        assert computed_cells(chosen, polygon) <= computed_cells(on_raster, lattice_polygon(whole, area))
        counts.add(len(needed))
        shapes.add(chosen.shape)
    assert len(counts) == 1
    if azimuth == 315:   # the view, borders, blends, the context around them and up to 31 cells of alignment
        assert counts == {1} and shapes <= {"896 x 1216", "928 x 1216"}, shapes


def test_a_tile_size_given_is_kept(models):
    info = load_model(models["identity"]).info
    rotation = Rotation(0, 5000, 5000, margin=22)
    assert choose_tiles(info, ShadeOptions(tile_size=512), rotation, Window(0, 0, 5000, 5000)).input_size == 512
    with pytest.raises(ShadingError, match="multiple of 32"):
        choose_tiles(info, ShadeOptions(tile_size=500), rotation, Window(0, 0, 5000, 5000))


@given(st.sampled_from([256, 512, 768, 1024, 1280]), st.integers(0, 60), st.integers(0, 4000), st.integers(0, 4000),
       st.integers(200, 1500), st.integers(200, 1500))
def test_every_tile_pools_the_terrain_in_the_phase_of_the_whole_run(size, blend, row, col, height, width):
    """Tiles lie whole poolings (32 cells) apart, and an area's lattice moves with it by whole poolings: a
    tile's first input cell falls on the grid in the same phase (mod 32) for every tile of any area."""
    border, paper = 50, SimpleNamespace(tiles=TileGeometry(256, 156, 0))   # a model of the paper's tiles
    tiles = TileGeometry(size, size - 2 * border, pooling_blend(paper, blend))
    assert tiles.step % 32 == 0 and blend <= tiles.blend < blend + 32
    area = Window(min(row, 5000 - height), min(col, 5000 - width), height, width)
    whole, part = (Rotation(0, 5000, 5000, margin=tiles.blend + SAMPLING_MARGIN, area=a) for a in (None, area))
    first_input_cells = {(k * tiles.step - tiles.border - rotation.offset[axis]) % 32
                         for rotation in (whole, part) for axis in (0, 1) for k in range(3)}
    assert len(first_input_cells) == 1
    u, v = part.to_lattice(area.row, area.col)
    assert u >= part.margin and v >= part.margin, "the area starts at least the margin into the lattice"


def test_a_blend_rounded_up_beyond_half_the_tile_is_rounded_down():
    paper = SimpleNamespace(tiles=TileGeometry(256, 156, 0))   # half the output tile: 78 cells
    assert [pooling_blend(paper, blend) for blend in (0, 20, 28, 29, 60, 70, 78)] == [28, 28, 28, 60, 60, 60, 60]
    with pytest.raises(ShadingError, match="half the output tile"):
        pooling_blend(paper, 79)
