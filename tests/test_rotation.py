"""The light's rotation (core/rotation.py) in numbers: the turned lattice starts `margin` cells in; and
sampling (core/sampling.py): bilinear, continued beyond the edges by point reflection, reading only cells
of the raster."""
import math

import numpy as np
import pytest

from relief_shading_plugin.core.rotation import Rotation
from relief_shading_plugin.core.sampling import sample, sample_axes

VALUES = np.arange(7 * 9, dtype=float).reshape(7, 9) ** 1.5   # no two steps alike


def read(row, col, rows, cols):
    """The raster's block; a block beyond the raster is an error, as GDAL's."""
    assert row >= 0 and col >= 0 and row + rows <= VALUES.shape[0] and col + cols <= VALUES.shape[1], \
        (row, col, rows, cols)
    return VALUES[row:row + rows, col:col + cols]


def bilinear_in(values, row, col):
    r, c = math.floor(row), math.floor(col)
    r1, c1 = min(r + 1, values.shape[0] - 1), min(c + 1, values.shape[1] - 1)
    fr, fc = row - r, col - c
    return ((values[r, c] * (1 - fc) + values[r, c1] * fc) * (1 - fr)
            + (values[r1, c] * (1 - fc) + values[r1, c1] * fc) * fr)


def bilinear(row, col):
    return bilinear_in(VALUES, row, col)


@pytest.mark.parametrize("rows, cols", [([1.0, 2.0, 6.0], [0.5, 3.25, 7.5]), ([0.5, 2.25, 5.5], [1.0, 8.0, 4.0]),
                                        ([6.0, 5.75, 0.0], [8.0, 7.5, 0.25]), ([2.0, 6.0], [3.0, 8.0])])
def test_sampling_is_bilinear_between_cells_and_exact_on_them(rows, cols):
    """Also where only one axis falls between cells, and on the last row and column."""
    rows, cols = np.array(rows), np.array(cols)
    np.testing.assert_allclose(sample(read, rows, cols, *VALUES.shape), [bilinear(r, c) for r, c in zip(rows, cols)])


def test_sampling_reflects_positions_beyond_the_edges_through_the_edge():
    """Beyond an edge, 2 x the edge's value minus the mirror image's: numpy's odd reflection, sampled
    bilinearly (also in a corner, beyond two edges)."""
    padded = np.pad(VALUES, 3, mode="reflect", reflect_type="odd")
    rows, cols = np.array([-1.0, -0.5, 7.0, 6.5, -2.0]), np.array([-2.0, 9.5, 3.0, -0.25, 4.0])
    expected = [bilinear_in(padded, r + 3, c + 3) for r, c in zip(rows, cols)]
    np.testing.assert_allclose(sample(read, rows, cols, *VALUES.shape), expected)


@pytest.mark.parametrize("angle", [0, 30, 90, 120, 180, 210, 270, 300, 352])
@pytest.mark.parametrize("height, width, margin", [(37, 61, 0), (64, 23, 22)])
def test_the_turned_raster_starts_margin_cells_into_its_lattice(angle, height, width, margin):
    """Every cell of the grid lands `margin` or more cells into the lattice, the first ones exactly there,
    and the lattice's extent holds them all."""
    rotation = Rotation(angle, height, width, margin)
    rows, cols = np.meshgrid(np.arange(height), np.arange(width), indexing="ij")
    u, v = rotation.to_lattice(rows.ravel(), cols.ravel())
    assert math.floor(u.min() + 1e-9) == margin and math.floor(v.min() + 1e-9) == margin
    assert rotation.extent == max(math.ceil(u.max() - 1e-9) - margin, math.ceil(v.max() - 1e-9) - margin) + 1
    back = rotation.to_grid(u, v)
    np.testing.assert_allclose(back, [rows.ravel(), cols.ravel()], atol=1e-9)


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
