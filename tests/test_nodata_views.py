"""Views of DEMs with holes (nodata) through one ShadingCache, as the live view shades them: a view
copies the region it reads as a run does, but fills only the blocks of the grid that hold its holes,
each once for all views on that grid, and none where it reads no hole; its pixels are those of the
same view filled as a run fills its region. On real holes: Mount St Helens' own, the margin that
warping Gabon's hills to UTM leaves, and the Kattegat's sea made nodata."""
import os
import tempfile
import threading

import numpy as np
import pytest
from osgeo import gdal

from rasters import dem, read
from relief_shading_plugin.core import ShadeOptions, ShadingCache, shade_dem
from relief_shading_plugin.core import cache as cache_module
from relief_shading_plugin.core import filling, raster_io
from relief_shading_plugin.core.dem_checks import DemFile
from relief_shading_plugin.core.grid import ground_cells, native_grid, shading_grid
from relief_shading_plugin.core.model import shipped_models
from relief_shading_plugin.core.raster_io import PlannedElevations, resampled, scan_area
from relief_shading_plugin.core.windows import Window

gdal.UseExceptions()

NETWORK = shipped_models()["neural_swisstopo_smr100"]


@pytest.fixture(scope="module")
def holed(tmp_path_factory):
    """{name: path} of DEMs with holes: Mount St Helens (2.7 % nodata), Gabon's hills warped to UTM 32N
    on 1200 x 1200 cells (114 cells of nodata in the margin along its northern edge) and the Kattegat
    with its sea as nodata (86 %; geographic: resampled onto square cells)."""
    folder = tmp_path_factory.mktemp("holed")
    margin, sea = str(folder / "gabon_margin.tif"), str(folder / "kattegat_sea.tif")
    gdal.Warp(margin, dem("gabon_tropical_hills_3arcsec"), width=1200, height=1200, resampleAlg="cubic",
              dstSRS="EPSG:32632")
    gdal.Translate(sea, dem("kattegat_coast_lowland_3arcsec"), noData=0)
    return {"st_helens": dem("mount_st_helens_volcano_30m"), "margin": margin, "sea": sea,
            "st_helens_float64": _in_float64(dem("mount_st_helens_volcano_30m"), str(folder / "float64.tif")),
            "st_helens_masked": _masked(dem("mount_st_helens_volcano_30m"), str(folder / "masked.tif"))}


def _in_float64(source, path):
    """Mount St Helens in 64-bit floats, 0.1 m higher: elevations that 32 bits cannot hold."""
    dataset = gdal.Translate(path, source, outputType=gdal.GDT_Float64)
    band = dataset.GetRasterBand(1)
    values = band.ReadAsArray()
    band.WriteArray(np.where(values == band.GetNoDataValue(), values, values + 0.1))
    band = dataset = None   # written out
    return path


def _masked(source, path):
    """Mount St Helens with its holes in a mask of its own rather than at a nodata value."""
    dataset = gdal.Translate(path, source)
    band = dataset.GetRasterBand(1)
    holes = band.ReadAsArray() == band.GetNoDataValue()
    band.DeleteNoDataValue()
    band.CreateMaskBand(gdal.GMF_PER_DATASET)
    band.GetMaskBand().WriteArray(np.where(holes, 0, 255).astype(np.uint8))
    band = dataset = None   # written out
    return path


@pytest.fixture
def fills(monkeypatch):
    """The blocks that each fill of a view fills, in the order filled."""
    filled, unpatched = [], filling.KeptFill._filled

    def recorded(self, window):
        blocks = unpatched(self, window)
        filled.append(sorted(blocks))
        return blocks

    monkeypatch.setattr(filling.KeptFill, "_filled", recorded)
    return filled


def extent(path, row, col, height, width, factor=1.0):
    """The extent of `height` x `width` cells of `factor` times the DEM's, from its cell (row, col)."""
    x0, dx, _, y0, _, dy = gdal.Open(path).GetGeoTransform()
    return (x0 + col * dx, y0 + (row + height * factor) * dy, x0 + (col + width * factor) * dx, y0 + row * dy)


def views_of(path):
    """Views of 200 x 240 cells at the DEM's cells, 1.5x and 2.5x (on the ground: as the live view
    sizes its cells), at a corner, in the middle and at an edge."""
    dataset = gdal.Open(path)
    height, width, ground = dataset.RasterYSize, dataset.RasterXSize, ground_cells(dataset)
    for factor in (1, 1.5, 2.5):
        rows, cols = min(200, height / factor), min(240, width / factor)
        for row, col in ((0, 0), ((height - rows * factor) / 2, (width - cols * factor) / 2),
                         (height - rows * factor, width / 3)):
            yield ShadeOptions(extent=extent(path, row, col, rows, cols, factor),
                               cell_size=None if factor == 1 else min(ground.x_m, ground.y_m) * factor)


def shaded(path, options, out, cache=None):
    shade_dem(path, str(out), NETWORK, options, cache=cache)
    return read(out)[0]


def _reads(path, factor, folder):
    """The elevations that blocks across a region of the DEM at `path` read on the grid of `factor`
    times its cells (at 2 and more, resampled from its pyramid), as a view reads them through a cache
    and as a run reads them; the blocks the view filled, and those that hold a hole of the region.
    Arrays and sets only: a failure's traceback keeps no dataset past QGIS's exit, which closes them."""
    dataset, cache = gdal.Open(path), ShadingCache(str(folder / "cache"))
    native, cells = native_grid(dataset), ground_cells(dataset)
    grid = shading_grid(native, cells, None if factor == 1 else min(cells.x_m, cells.y_m) * factor)
    source = dataset if grid == native else \
        resampled(dataset, 1, grid, str(folder), cache.pyramid(dataset, 1, native, grid))
    scanned = scan_area(dataset, 1, Window(0, 0, dataset.RasterYSize, dataset.RasterXSize))
    region = Window(grid.height // 4, 0, grid.height // 2, grid.width * 2 // 3)
    run, view = (PlannedElevations(source, 1, DemFile.of(dataset, 1), scanned, region, str(folder / name),
                                   cache=kept) for name, kept in (("run", None), ("view", cache)))
    rows, cols = np.nonzero(~view.band_values(region.row, region.col, region.height, region.width)[1])
    holding = {((region.row + row) // filling.BLOCK, (region.col + col) // filling.BLOCK)
               for row, col in zip(rows, cols)}
    bottom, right = region.row + region.height, region.col + region.width
    blocks = ((region.row, region.col, region.height, region.width),
              (region.row + 17, 5, region.height // 3, region.width // 2), (bottom - 40, right - 60, 40, 60))
    return ([view.read(*block) for block in blocks], [run.read(*block) for block in blocks], set(view.filled.blocks),
            holding)


@pytest.mark.parametrize("name", ["st_helens", "st_helens_float64", "st_helens_masked", "margin", "sea"])
@pytest.mark.parametrize("factor", [1, 1.5, 3])
def test_a_view_reads_the_elevations_that_a_run_reads(holed, tmp_path, name, factor):
    """The elevations that the tiles of a view read through the cache are bit for bit those of the same
    region filled as a run fills it, on the DEM's cells and resampled onto coarser ones (the DEM in
    64-bit floats, holes in a mask of their own). From the pyramid of an integer DEM, GDAL reads a cell
    in one window a metre off its value in another now and then: a hole filled in its own window is
    then within a metre of the run's. The view filled the blocks that hold a hole, and no other."""
    for name_of in ("run", "view"):
        (tmp_path / name_of).mkdir()
    view, run, filled, holding = _reads(holed[name], factor, tmp_path)
    for of_view, of_run in zip(view, run):
        if factor < 2:
            assert np.array_equal(of_view, of_run)
        else:
            assert np.abs(of_view - of_run).max() <= 1 and np.mean(of_view != of_run) < 1e-3
    assert filled == holding


@pytest.mark.parametrize("name", ["st_helens", "margin", "sea"])
def test_views_fill_near_the_holes_as_a_run_fills_its_region(holed, tmp_path, fills, monkeypatch, name):
    """Each view through one cache has the pixels of the same view filled as a run fills the region it
    reads (the cache's fill turned off, its pyramid read alike); some views fill blocks."""
    path, cache = holed[name], ShadingCache(str(tmp_path / "cache"))
    for number, options in enumerate(views_of(path)):
        view = shaded(path, options, tmp_path / f"{number}.tif", cache)
        with monkeypatch.context() as filled_as_a_run:
            filled_as_a_run.setattr(raster_io, "KEPT_CELLS", 0)
            alone = shaded(path, options, tmp_path / f"{number}_alone.tif", cache)
        assert np.array_equal(view, alone), f"view {number}"
    assert fills


def test_a_view_that_reads_no_hole_fills_nothing(holed, tmp_path, fills):
    """In the middle of the DEM with a margin of nodata, a view fills no block, as on a DEM without
    holes; at the edge, it fills the blocks there only."""
    path, cache = holed["margin"], ShadingCache()
    middle = ShadeOptions(extent=extent(path, 500, 500, 200, 200))
    assert np.array_equal(shaded(path, middle, tmp_path / "middle.tif", cache),
                          shaded(path, middle, tmp_path / "middle_alone.tif"))
    assert fills == []
    shaded(path, ShadeOptions(extent=extent(path, 0, 0, 200, 200)), tmp_path / "edge.tif", cache)
    assert fills and {row for fill in fills for row, _ in fill} == {0}, "the blocks along the northern edge"


def test_each_block_is_filled_once_per_version_of_the_dem(holed, tmp_path, fills):
    """Views panned over Mount St Helens' holes fill each block once; the DEM rewritten on disk is
    filled again, and its new elevations shade."""
    path = str(tmp_path / "dem.tif")
    gdal.Translate(path, holed["st_helens"])
    cache = ShadingCache()
    for col in (0, 40, 80, 40, 0):
        shaded(path, ShadeOptions(extent=extent(path, 100, col, 250, 240)), tmp_path / "view.tif", cache)
    blocks = [block for fill in fills for block in fill]
    assert blocks and len(blocks) == len(set(blocks))
    once = len(fills)
    shaded(path, ShadeOptions(extent=extent(path, 100, 0, 250, 240)), tmp_path / "view.tif", cache)
    assert len(fills) == once, "the same view again: nothing filled"
    dataset = gdal.Open(path, gdal.GA_Update)
    band = dataset.GetRasterBand(1)
    values = band.ReadAsArray()
    band.WriteArray(np.where(values == band.GetNoDataValue(), values, values * 2))
    band = dataset = None   # written out
    os.utime(path, ns=(os.stat(path).st_atime_ns, os.stat(path).st_mtime_ns + 10 ** 9))
    options = ShadeOptions(extent=extent(path, 100, 0, 250, 240))
    assert np.array_equal(shaded(path, options, tmp_path / "rewritten.tif", cache),
                          shaded(path, options, tmp_path / "rewritten_alone.tif"))
    assert len(fills) > once


def test_views_leave_no_file_behind_and_keep_at_most_their_bytes(holed, tmp_path, monkeypatch):
    """Views leave no file behind: none in the working folder nor in the temporary one (the runs' own
    folders, GDAL's work files), and the cache's folder holds the pyramid only. The filled blocks kept
    stay within FILLS_KEPT bytes, the least recently used dropped: a view after fills them again alike."""
    work, scratch, out = tmp_path / "work", tmp_path / "scratch", tmp_path / "out"
    for folder in (work, scratch, out):
        folder.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    monkeypatch.setenv("CPL_TMPDIR", str(scratch))
    monkeypatch.setattr(cache_module, "FILLS_KEPT", 2 * 4 * filling.BLOCK ** 2)
    path, cache = holed["margin"], ShadingCache(str(tmp_path / "cache"))
    views = list(views_of(path))
    for number, options in enumerate(views):
        shaded(path, options, out / f"{number}.tif", cache)
    assert os.listdir(work) == [] and os.listdir(scratch) == []
    assert sorted(os.listdir(out)) == sorted(f"{number}.tif" for number in range(len(views)))
    assert all(sorted(os.listdir(tmp_path / "cache" / folder)) == ["dem.vrt", "dem.vrt.ovr"]
               for folder in os.listdir(tmp_path / "cache"))
    assert 0 < cache._fill_bytes <= cache_module.FILLS_KEPT
    assert np.array_equal(shaded(path, views[0], tmp_path / "again.tif", cache), read(out / "0.tif")[0])


def test_threads_sharing_one_cache_fill_each_block_once(holed, tmp_path, fills):
    """Four threads shading views of the Kattegat through one cache at once: each view has the pixels of
    a run, and no block is filled twice."""
    path, cache = holed["sea"], ShadingCache()
    views = [ShadeOptions(extent=extent(path, row, col, 260, 300)) for row, col in ((300, 300), (340, 380),
                                                                                     (380, 300), (300, 420))]
    shaded_by_threads, failures = {}, []

    def shade(number):
        try:
            shaded_by_threads[number] = shaded(path, views[number], tmp_path / f"{number}.tif", cache)
        except Exception as error:   # noqa: BLE001 (said by the test's thread)
            failures.append(error)

    threads = [threading.Thread(target=shade, args=(number,)) for number in range(len(views))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not failures
    blocks = [block for fill in fills for block in fill]
    assert blocks and len(blocks) == len(set(blocks))
    for number, options in enumerate(views):
        assert np.array_equal(shaded_by_threads[number], shaded(path, options, tmp_path / f"{number}_alone.tif"))
