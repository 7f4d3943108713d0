"""Real DEMs from ../shared/data and small rasters written for a test."""
import os

import numpy as np
import pytest
from osgeo import gdal, osr

gdal.UseExceptions()
osr.UseExceptions()
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# the shared data beside the checkout; elsewhere for a copy of the tree (make mutants runs one in mutants/)
SHARED = os.environ.get("NEURAL_HILLSHADE_SHARED", os.path.join(ROOT, "..", "shared"))
DEMS = os.path.join(SHARED, "data", "dems")
# the Terrain Tiles DEM of Interlaken, with Lake Thun and Lake Brienz
INTERLAKEN = os.path.join(SHARED, "data", "interlaken", "dem_terraintiles_25m.tif")


def dem(name):
    path = os.path.join(DEMS, name + ".tif")
    if not os.path.exists(path):
        pytest.skip(f"the shared data ({DEMS}) is not here")
    return path


def read(path):
    dataset = gdal.Open(str(path))
    return dataset.GetRasterBand(1).ReadAsArray(), dataset


def bounds(dataset):
    """(west, south, east, north) of a north-up raster."""
    x0, dx, _, y0, _, dy = dataset.GetGeoTransform()
    return np.array([x0, y0 + dy * dataset.RasterYSize, x0 + dx * dataset.RasterXSize, y0])


def write_dem(path, array, geotransform=(0, 30, 0, 0, 0, -30), epsg=32611, nodata=None):
    dataset = gdal.GetDriverByName("GTiff").Create(str(path), array.shape[1], array.shape[0], 1, gdal.GDT_Float32)
    dataset.SetGeoTransform(geotransform)
    if epsg:
        srs = osr.SpatialReference()
        srs.ImportFromEPSG(epsg)
        dataset.SetProjection(srs.ExportToWkt())
    if nodata is not None:
        dataset.GetRasterBand(1).SetNoDataValue(nodata)
    dataset.GetRasterBand(1).WriteArray(np.asarray(array, np.float32))
    dataset = None
    return str(path)


def crop_dem(source, path, col, row, width, height):
    gdal.Translate(str(path), source, srcWin=[col, row, width, height])
    return str(path)


def tiled_copy(source, path):
    """A copy of `source` as a GeoTIFF of 256 x 256 tiles, which it writes after its header, row by row."""
    gdal.Translate(str(path), source, creationOptions=["TILED=YES"])
    return str(path)


def end_of_tiles(path, kept=0):
    """Where the tiled GeoTIFF at `path` ends cut short after its header and its first `kept` tiles."""
    dataset = gdal.Open(str(path))
    band = dataset.GetRasterBand(1)
    across = -(-dataset.RasterXSize // band.GetBlockSize()[0])
    return int(band.GetMetadataItem(f"BLOCK_OFFSET_{kept % across}_{kept // across}", "TIFF"))


def cut_short(path, kept=0):
    """The tiled GeoTIFF at `path` cut short, its header intact: a download or a copy that stopped."""
    os.truncate(path, end_of_tiles(path, kept))
    return str(path)


def rgba_levels(path):
    """Every level of an RGBA COG as (4, rows, cols), the full resolution first."""
    dataset = gdal.Open(str(path))   # held while its bands read
    bands = [dataset.GetRasterBand(number) for number in range(1, 5)]
    return [dataset.ReadAsArray()] + [np.stack([band.GetOverview(index).ReadAsArray() for band in bands])
                                      for index in range(bands[0].GetOverviewCount())]


def under_cells(values, level):
    """The sums of `values` ((rows, cols), or (bands, rows, cols)) under each cell of overview `level`:
    2^level cells a side, fewer at the right and bottom edges."""
    starts = [np.arange(0, size, 2 ** level) for size in values.shape[-2:]]
    return np.add.reduceat(np.add.reduceat(values.astype(np.int64), starts[0], axis=-2), starts[1], axis=-1)


def overview_cells(levels, level, data=None):
    """The cells of overview `level` of a COG: the mean of the cells with data under each (`data`, by
    default those not 0; of RGBA, those whose alpha is not 0), rounded half up; 0 where none has data."""
    data = levels > 0 if data is None else data
    sums, counts = under_cells(np.where(data, levels, 0), level), under_cells(data, level)
    return np.where(counts > 0, np.floor(sums / np.maximum(counts, 1) + 0.5), 0)


# A preview (EXTENT) shades its cells as the whole run does, to within this many grey levels at most and
# on average: where the whole run blends two tiles, the preview may have one (README, "A quick preview").
# Measured on three DEMs: at most 3, on average 0.23; with tiles in other pooling phases, or without the
# context beyond the extent, up to 21 and 3 on average.
PREVIEW_MAX_LEVELS, PREVIEW_MEAN_LEVELS = 3, 0.25


def assert_as_in_the_whole_run(preview, whole_cells):
    """A preview's pixels against those cells of the whole run: nodata alike, grey levels within the above."""
    preview, whole_cells = np.asarray(preview, int), np.asarray(whole_cells, int)
    assert preview.shape == whole_cells.shape
    assert np.array_equal(preview == 0, whole_cells == 0), "nodata where the whole run has it"
    difference = np.abs(preview - whole_cells)
    assert difference.max() <= PREVIEW_MAX_LEVELS and difference.mean() <= PREVIEW_MEAN_LEVELS, \
        (difference.max(), difference.mean())
