"""Views of one DEM, run after run in one process as the live view shades them: the ShadingCache keeps
the network's session, the DEM's scan and its pyramid, a view reads and resamples only its own cells,
and its tones are the whole DEM's wherever it lies and at whatever cells."""
import os

import numpy as np
import pytest
from osgeo import gdal

from rasters import dem, read
from relief_shading_plugin.core import ShadeOptions, ShadingCache, shade_dem
from relief_shading_plugin.core import model as model_module
from relief_shading_plugin.core import plan as plan_module
from relief_shading_plugin.core import public
from relief_shading_plugin.core.grid import ground_cells, native_grid, shading_grid
from relief_shading_plugin.core.model import shipped_models
from relief_shading_plugin.core.raster_io import resampled
from scripts.water_polygons import KATTEGAT_SEA, water_polygons

gdal.UseExceptions()

NETWORK = shipped_models()["neural_swisstopo_smr100"]


def corner_extent(path, row, col, height, width, factor=1.0):
    """The extent of `height` x `width` cells of `factor` times the DEM's, from its cell (row, col)."""
    x0, dx, _, y0, _, dy = gdal.Open(path).GetGeoTransform()
    return (x0 + col * dx, y0 + (row + height * factor) * dy, x0 + (col + width * factor) * dx, y0 + row * dy)


@pytest.fixture
def counted(monkeypatch):
    """How often runs load a model and scan a DEM."""
    calls = {"load": 0, "scan": 0}
    load, scan = model_module.load_model, public.scan_area

    def counted_load(*args, **kwargs):
        calls["load"] += 1
        return load(*args, **kwargs)

    def counted_scan(*args, **kwargs):
        calls["scan"] += 1
        return scan(*args, **kwargs)

    monkeypatch.setattr(public, "load_model", counted_load)
    monkeypatch.setattr(public, "scan_area", counted_scan)
    return calls


def test_views_through_a_cache_load_the_network_and_scan_the_dem_once(counted, tmp_path):
    """Three views of San Gabriel (panned, then at 1.5 x the cells) through one cache: one model load,
    one scan; each view's pixels are those of a run without the cache."""
    source = dem("san_gabriel_mountains_30m")
    cache = ShadingCache()
    views = [(ShadeOptions(extent=corner_extent(source, 100, 200, 300, 400)), "a"),
             (ShadeOptions(extent=corner_extent(source, 150, 260, 300, 400)), "b"),
             (ShadeOptions(extent=corner_extent(source, 50, 100, 300, 400, 1.5), cell_size=45.0), "c")]
    for options, name in views:
        shade_dem(source, str(tmp_path / f"{name}.tif"), NETWORK, options, cache=cache)
    assert counted == {"load": 1, "scan": 1}
    for options, name in views:
        shade_dem(source, str(tmp_path / f"{name}_alone.tif"), NETWORK, options)
        assert np.array_equal(read(tmp_path / f"{name}.tif")[0], read(tmp_path / f"{name}_alone.tif")[0])
    assert counted == {"load": 4, "scan": 4}


def test_a_dem_rewritten_on_disk_is_scanned_again(counted, tmp_path):
    path = str(tmp_path / "dem.tif")
    gdal.Translate(path, dem("mount_st_helens_volcano_30m"))
    cache = ShadingCache()
    shade_dem(path, str(tmp_path / "a.tif"), NETWORK, cache=cache)
    dataset = gdal.Open(path, gdal.GA_Update)
    dataset.GetRasterBand(1).WriteArray(dataset.GetRasterBand(1).ReadAsArray() + 100)
    dataset = None
    os.utime(path, ns=(os.stat(path).st_atime_ns, os.stat(path).st_mtime_ns + 10 ** 9))
    result = shade_dem(path, str(tmp_path / "b.tif"), NETWORK, cache=cache)
    assert counted["scan"] == 2 and result.z_range[1] == pytest.approx(2543 + 100)


@pytest.mark.parametrize("cell_size", [None, 45.0, 90.0])
def test_the_tones_are_the_whole_dems_at_any_cells_and_extent(tmp_path, cell_size):
    """The elevation range is the DEM's own cells' (2543 m atop Mount St Helens), not that of the
    resampled cells (cubic overshoots) nor of the extent's: panning and zooming keep the tones."""
    source = dem("mount_st_helens_volcano_30m")
    values, dataset = read(source)
    valid = values != dataset.GetRasterBand(1).GetNoDataValue()
    low = corner_extent(source, 350, 20, 100, 100)   # the lower slopes only
    result = shade_dem(source, str(tmp_path / "view.tif"), NETWORK, ShadeOptions(extent=low, cell_size=cell_size))
    assert result.z_range == (values[valid].min(), values[valid].max())


def _resampled_part_whole_and_warped(source, cells, folder):
    """Of the DEM at `source` resampled onto the grid of `cells` metres: a block of 30 x 40 cells read
    from a VRT of its own, the whole from another, and GDAL's cubic warp of the DEM onto the grid.
    Arrays only: a failure's traceback keeps no dataset past QGIS's exit, which closes them all."""
    dataset = gdal.Open(source)
    grid = shading_grid(native_grid(dataset), ground_cells(dataset), cells)
    for name in ("part", "whole"):
        (folder / name).mkdir()
    alone, vrt = (resampled(dataset, 1, grid, str(folder / name)) for name in ("part", "whole"))
    part = alone.GetRasterBand(1).ReadAsArray(17, 23, 40, 30)
    whole = vrt.GetRasterBand(1).ReadAsArray()
    warped = gdal.Warp("", dataset, format="MEM", outputBounds=grid.bounds, width=grid.width, height=grid.height,
                       resampleAlg="cubic", outputType=gdal.GDT_Float32).ReadAsArray()
    return part, whole, warped


def test_a_part_of_the_resampled_dem_reads_as_in_the_whole(tmp_path):
    """The resampled DEM is a VRT whose cells are resampled where read: a block read alone has the values
    it has in the whole (so a view resamples only its own cells), close to GDAL's cubic warp. Not equal
    to it: two code paths of GDAL, which agree on GDAL 3.6 and differ by 0.15 m on average on GDAL 3.13
    (4 m at most); the warp a tenth of a cell misplaced is 0.8 m away on average, nearest neighbours
    2.7 m."""
    source = dem("mongon_desert_hills_30m")   # float elevations: no rounding in the warp; 856 m of relief
    part, whole, warped = _resampled_part_whole_and_warped(source, 40.0, tmp_path)
    assert np.array_equal(part, whole[23:53, 17:57])
    apart = np.abs(whole - warped)[3:-3, 3:-3]   # the warp's edges see no cells beyond the DEM
    assert apart.mean() < 0.3 and apart.max() < 0.01 * (whole.max() - whole.min())


def test_a_zoomed_out_view_reads_the_pyramid_built_once(tmp_path):
    """At 5 times the DEM's cells, the first view builds the DEM's pyramid in the cache's folder and later
    views read it; the shading stays close to the one resampled from every cell of the DEM."""
    source = str(tmp_path / "large.tif")
    gdal.Translate(source, dem("gabon_tropical_hills_3arcsec"), width=2400, height=2400, resampleAlg="cubic",
                   outputType=gdal.GDT_Float32, creationOptions=["TILED=YES"])
    cache, folder = ShadingCache(str(tmp_path / "cache")), tmp_path / "cache"
    cells = 5 * shade_dem(source, str(tmp_path / "native.tif"), NETWORK, cache=cache).cell_size_m
    assert not folder.exists(), "no pyramid for the DEM's own cells"
    shade_dem(source, str(tmp_path / "whole.tif"), NETWORK, ShadeOptions(cell_size=cells), cache=cache)
    built = sorted(os.listdir(folder))
    assert len(built) == 1 and sorted(os.listdir(folder / built[0])) == ["dem.vrt", "dem.vrt.ovr"]
    stamp = os.stat(folder / built[0] / "dem.vrt.ovr").st_mtime_ns
    view = ShadeOptions(cell_size=cells, extent=corner_extent(source, 500, 700, 120, 150, 5))
    shade_dem(source, str(tmp_path / "view.tif"), NETWORK, view, cache=cache)
    assert os.stat(folder / built[0] / "dem.vrt.ovr").st_mtime_ns == stamp and len(os.listdir(folder)) == 1
    shade_dem(source, str(tmp_path / "from_every_cell.tif"), NETWORK, ShadeOptions(cell_size=cells))
    pyramid, every = (read(tmp_path / f"{name}.tif")[0].astype(int) for name in ("whole", "from_every_cell"))
    assert np.abs(pyramid - every).mean() < 2 and np.corrcoef(pyramid.ravel(), every.ravel())[0, 1] > 0.98


def test_views_with_water_burn_it_once_per_cells(tmp_path, monkeypatch):
    """The Kattegat sea burnt once for two views on the DEM's cells and once more for a view at other
    cells; each view's pixels are those of a run without the cache."""
    source = dem("kattegat_coast_lowland_3arcsec")
    sea = water_polygons(source, str(tmp_path / "sea.gpkg"), **KATTEGAT_SEA)
    burnt, water_bodies = [], plan_module.water_bodies

    def counted(*args, **kwargs):
        burnt.append(args[3])   # the grid
        return water_bodies(*args, **kwargs)

    monkeypatch.setattr(plan_module, "water_bodies", counted)
    cache = ShadingCache()
    views = {"a": ShadeOptions(water=sea, extent=corner_extent(source, 200, 300, 400, 500)),
             "b": ShadeOptions(water=sea, extent=corner_extent(source, 260, 340, 400, 500)),
             "c": ShadeOptions(water=sea, cell_size=250.0, extent=corner_extent(source, 100, 100, 300, 300, 2.6))}
    for name, options in views.items():
        shade_dem(source, str(tmp_path / f"{name}.tif"), NETWORK, options, cache=cache)
    assert len(burnt) == 2
    for name, options in views.items():
        shade_dem(source, str(tmp_path / f"{name}_alone.tif"), NETWORK, options)
        assert np.array_equal(read(tmp_path / f"{name}.tif")[0], read(tmp_path / f"{name}_alone.tif")[0])
