"""Sheet edges: the outermost cells of a shading are shaded like their neighbours; how cells beyond
the edges are continued: tests/test_rotation.py."""
import os

import pytest
from osgeo import gdal

from relief_shading_plugin.core import shade_dem
from relief_shading_plugin.core.model import DEFAULT_MODEL, shipped_models
from seams import DEMS, edge_ring

gdal.UseExceptions()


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

