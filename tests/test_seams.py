"""No tile grid on flat land: the open Kattegat sea is one even tone at the defaults.

The paper's U-Net pads its convolutions with zeros: on flat land it drew a tile's cells 20-60 cells
inside the output edge about 1 grey level darker, and the tile overlaps showed as a grid (the range
of the open sea's column means 0.97 grey levels, 2.92 at CONTRAST=3). The shipped networks pad by
repeating the tile's edge, so flat land gives the same tone anywhere in a tile.
"""
import pytest
from osgeo import gdal

from relief_shading_plugin.core import ShadeOptions, shade_dem
from relief_shading_plugin.core.model import DEFAULT_MODEL, shipped_models
from seams import KATTEGAT, on_grid_of, sea_seams

gdal.UseExceptions()


@pytest.mark.slow
@pytest.mark.parametrize("contrast, most", [(None, 0.25), (3.0, 0.5)])
def test_the_open_sea_shows_no_tile_grid(contrast, most, tmp_path):
    out = str(tmp_path / "kattegat.tif")
    shade_dem(KATTEGAT, out, shipped_models()[DEFAULT_MODEL], ShadeOptions(contrast=contrast))
    columns, rows = sea_seams(gdal.Open(out).ReadAsArray(), on_grid_of(KATTEGAT, out))
    assert columns <= most and rows <= most, f"range of column means {columns:.2f}, of row means {rows:.2f}"
