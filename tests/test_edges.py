"""Sheet edges: the outermost cells of a shading are shaded like their neighbours (issue 15)."""
import os

import numpy as np
import pytest
from osgeo import gdal

from relief_shading_plugin.core import shade_dem
from relief_shading_plugin.core.model import DEFAULT_MODEL, shipped_models
from relief_shading_plugin.core.rotation import sample, sample_axes
from seams import DEMS, edge_ring

PLANE = lambda rows, cols: 3.0 * rows - 2.0 * cols + 100.0


def plane_reader(height, width):
    values = PLANE(*np.mgrid[0:height, 0:width].astype(float))
    return lambda row, col, h, w: values[row:row + h, col:col + w]


def test_a_plane_continues_as_the_same_plane_beyond_the_edges():
    """A mirror would fold the plane back at the edge (a ridge or trough along it, flat outermost cells);
    reflected through its edge points it keeps its slope."""
    rows, cols = np.arange(-40, 50), np.arange(-30, 60)   # beyond every edge of a 10 x 20 raster, corners too
    values = sample_axes(plane_reader(10, 20), rows, cols, 10, 20)
    np.testing.assert_allclose(values, PLANE(*np.meshgrid(rows, cols, indexing="ij")), atol=1e-9)


def test_a_plane_turned_and_sampled_between_cells_stays_the_plane_beyond_the_edges():
    angle = np.radians(33.0)
    u, v = np.meshgrid(np.linspace(-25, 35, 41), np.linspace(-15, 45, 37), indexing="ij")
    rows, cols = u * np.cos(angle) + v * np.sin(angle), -u * np.sin(angle) + v * np.cos(angle)
    values = sample(plane_reader(10, 20), rows, cols, 10, 20)
    np.testing.assert_allclose(values, PLANE(rows, cols), atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["san_gabriel_mountains_30m", "mongon_desert_hills_30m"])
def test_outermost_cells_are_shaded_like_their_neighbours(name, tmp_path):
    """Mirrored at the edges, the outermost cells had no slope across the edge: their pair with the next
    cells differed 2.2-3.5x (San Gabriel) and up to 7.8x (Mongon) as much as inner pairs; gdaldem
    -compute_edges reads 0.5-1.2 there. A ring also stands out from the pairs right beside it."""
    out = str(tmp_path / "shading.tif")
    shade_dem(os.path.join(DEMS, name + ".tif"), out, shipped_models()[DEFAULT_MODEL])
    shading = gdal.Open(out).ReadAsArray()
    assert max(edge_ring(shading).values()) <= 1.5   # Mongon's top rows are rougher than its inside: gdaldem 1.24
    assert max(edge_ring(shading, "next").values()) <= 1.3


def test_beyond_a_small_raster_the_continuation_stays_within_its_elevations():
    """A network tile reaches far beyond a small DEM: there a slope runs up (or down) to the DEM's highest
    (lowest) elevation and no further; next to the edge it is still the plane."""
    rows, cols = np.arange(-40, 50), np.arange(-30, 60)
    inside = PLANE(*np.mgrid[0:10, 0:20].astype(float))
    limits = (inside.min(), inside.max())
    values = sample_axes(plane_reader(10, 20), rows, cols, 10, 20, limits=limits)
    assert values.min() == limits[0] and values.max() == limits[1]
    near_rows, inside_cols = (rows >= -3) & (rows <= 12), (cols >= 0) & (cols < 20)   # 3 cells beyond the top and bottom
    plane = PLANE(*np.meshgrid(rows[near_rows], cols[inside_cols], indexing="ij"))
    np.testing.assert_allclose(values[np.ix_(near_rows, inside_cols)], np.clip(plane, *limits), atol=1e-9)
