"""GDAL input and output: the elevation raster to shade and the 8-bit shading written safely."""
import contextlib
import os
import tempfile
import threading

import numpy as np
from osgeo import gdal

from .dem_checks import DemFile, reading
from .errors import ShadingError
from .filling import (FILLED, KEPT_CELLS, KeptFill, fill_holes, filled_bytes, filled_region, source_identity,
                      values_and_valid)
from .space import check_free_space, disk_space_checked

CHUNK_ROWS = 512   # rows per read when scanning the whole raster


@contextlib.contextmanager
def gdal_exceptions():
    """GDAL errors as exceptions inside the core, without changing the setting for QGIS."""
    previous = gdal.GetUseExceptions()
    gdal.UseExceptions()
    try:
        yield
    finally:
        if not previous:
            gdal.DontUseExceptions()


@contextlib.contextmanager
def _errors_ignored():
    """GDAL's errors in the block neither shown nor raised. Its exceptions are turned off for the block
    where GDAL lets them be: GDAL 3.6 refuses while ogr's or osr's were turned on after gdal's (another
    plugin, a test); they then stay on, and what they raise in the block is dropped."""
    previous = gdal.GetUseExceptions()
    try:
        gdal.DontUseExceptions()
        turned_off = previous
    except RuntimeError:
        turned_off = False
    gdal.PushErrorHandler("CPLQuietErrorHandler")
    try:
        yield
    except RuntimeError:
        pass
    finally:
        gdal.PopErrorHandler()
        if turned_off:
            gdal.UseExceptions()


class Elevations:
    """The DEM on the shading grid: elevations with holes filled, and which cells hold data. Blocks are
    read by the thread that prepares tiles and by the one that writes windows; GDAL lets one thread at
    a time use a dataset, hence the lock. `dem` (dem_checks.DemFile): the DEM the grid's cells are read
    from, which a failed read names."""

    def __init__(self, dataset, band_index, dem, scanned, workdir, water=None):
        self._lock = threading.Lock()
        self._keep = [dataset]
        self.water = water   # water.Water, whose cells read as their body's level
        self.dem = dem
        self.band = dataset.GetRasterBand(band_index)
        self.height, self.width = dataset.RasterYSize, dataset.RasterXSize
        self.z_min, self.z_max, self.missing = scanned   # the whole DEM's (scan_area)
        if not np.isfinite(self.z_min):
            raise ShadingError("The raster holds no data: every cell is nodata. Check the band and its "
                               "nodata value.")
        self.filled = self.band
        if self.missing:
            self.filled = self._fill(dataset, band_index, workdir)

    def _from_dem(self, row, col, rows, cols):
        """A read of the grid's cells (row, col, rows, cols) from the DEM: a failure names its cells."""
        return reading(self.dem, *self.dem.under(self.height, self.width, row, col, rows, cols))

    def _fill(self, dataset, band_index, workdir):
        """The band with its holes filled, as read(): the whole raster's, filled in `workdir`."""
        return _RegionBand(self._copy(dataset, band_index, workdir), 0, 0)

    def _copy(self, dataset, band_index, workdir, filled=True):
        """A copy of the band in `workdir` in 32-bit floats, its holes filled (unless not `filled`), so
        that coastlines and gaps do not shade as cliffs."""
        path = os.path.join(workdir, "filled.tif")
        space = (workdir, filled_bytes(dataset.RasterYSize, dataset.RasterXSize), FILLED)
        check_free_space(*space)
        with disk_space_checked(*space):
            copy = gdal.Translate(path, dataset, bandList=[band_index], outputType=gdal.GDT_Float32,
                                  creationOptions=["TILED=YES", "BIGTIFF=IF_SAFER"])
            if filled:
                fill_holes(copy.GetRasterBand(1))
            copy.FlushCache()   # a full disk fails here, not at a later read
        self._keep.append(copy)
        return copy.GetRasterBand(1)

    def read(self, row, col, rows, cols):
        """Elevations of a block as the network sees them: holes filled (cells too far from any data
        take the lowest elevation), water flat."""
        with self._lock:
            if not self.missing:
                with self._from_dem(row, col, rows, cols):
                    values = self.band.ReadAsArray(col, row, cols, rows).astype(np.float64)
            else:
                values, valid = self.filled.read(row, col, rows, cols)
                values[~valid] = self.z_min
        return values if self.water is None else self.water.flatten(values, row, col)

    def band_values(self, row, col, rows, cols):
        """The DEM's own elevations of a block, and which of them hold data."""
        with self._lock, self._from_dem(row, col, rows, cols):
            return values_and_valid(self.band, row, col, rows, cols)

    def any_data(self, row, col, rows, cols):
        """Whether a cell of a block holds data by the DEM's mask (a NaN where the mask has none counts)."""
        if not self.missing:
            return True
        with self._lock, self._from_dem(row, col, rows, cols):
            return bool(self.band.GetMaskBand().ReadAsArray(col, row, cols, rows).any())

    def valid(self, row, col, rows, cols):
        if not self.missing:
            return np.ones((rows, cols), bool)
        return self.band_values(row, col, rows, cols)[1]


class _RegionBand:
    """A band read with its cells shifted: cell (r, c) is the band's (r - row, c - col). So a copy of a
    region of a raster reads in the whole raster's cells (row, col: the region's corner). Cells beyond
    the band fail to read (GDAL: access window out of range), never return other cells."""

    def __init__(self, band, row, col):
        self.band, self.row, self.col = band, row, col

    def ReadAsArray(self, col, row, cols, rows):  # noqa: N802 (GDAL's names, as Elevations reads bands)
        return self.band.ReadAsArray(col - self.col, row - self.row, cols, rows)

    def GetMaskBand(self):  # noqa: N802
        return _RegionBand(self.band.GetMaskBand(), self.row, self.col)

    def read(self, row, col, rows, cols):
        """(values, valid) of a block, as Elevations reads its filled band."""
        return values_and_valid(self, row, col, rows, cols)


class PlannedElevations(Elevations):
    """Elevations as a process that shades one area sees them: lowest, highest and nodata cells from
    the plan's one scan of the whole raster (`scanned`), and holes filled only around `region` (a
    Window of the cells read; None: nothing is read, as in planning), in `workdir`. GDAL's fill looks
    at most FILL_DISTANCE cells away along rows and columns, so filling the region grown by that much
    gives its cells the values that the fill of the whole raster gives them (filling.py). With `cache`
    (a ShadingCache), a region of at most KEPT_CELLS cells is copied alike, and only the blocks that hold
    its holes are filled, each once for the runs after on the same grid (filling.KeptFill)."""

    def __init__(self, dataset, band_index, dem, scanned, region=None, workdir=None, water=None, cache=None):
        self._region, self._cache = region, cache
        super().__init__(dataset, band_index, dem, scanned, workdir, water)

    def _fill(self, dataset, band_index, workdir):
        if self._region is None:
            return None
        top, left, bottom, right = filled_region(self._region, self.height, self.width)
        view = gdal.Translate("", dataset, format="VRT", bandList=[band_index],
                              srcWin=[left, top, right - left, bottom - top])
        self._keep.append(view)
        kept = self._cache is not None and self._region.size <= KEPT_CELLS
        with self._from_dem(top, left, bottom - top, right - left):
            copy = _RegionBand(self._copy(view, 1, workdir, filled=not kept), top, left)
            if not kept:
                return copy
            return KeptFill(dataset, band_index, self.dem, self._region, copy,
                            self._cache.fills(self.dem, source_identity(dataset, band_index)))


def scan_area(dataset, band_index, area):
    """(lowest, highest elevation, nodata cells) of the cells of `area` (a Window) of the raster's band,
    read CHUNK_ROWS rows at a time; a read that fails names the DEM's cells. An area may lack data where
    the raster does not, so an empty area is no error here. The scan of a whole raster, split into
    areas, is their lowest lowest, highest highest and summed nodata cells."""
    band, dem = dataset.GetRasterBand(band_index), DemFile.of(dataset, band_index)
    z_min, z_max, missing = np.inf, -np.inf, 0
    for row in range(area.row, area.row + area.height, CHUNK_ROWS):
        rows = min(CHUNK_ROWS, area.row + area.height - row)
        with reading(dem, row, area.col, rows, area.width):
            values, valid = values_and_valid(band, row, area.col, rows, area.width)
        missing += int(valid.size - valid.sum())
        if valid.any():
            z_min, z_max = min(z_min, values[valid].min()), max(z_max, values[valid].max())
    return float(z_min), float(z_max), missing


def resampled(dataset, band_index, grid, workdir, pyramid=None, metres=1.0):
    """The band resampled (cubic) onto `grid`, which covers the same extent in the same CRS, as a VRT:
    only the cells that are read get resampled, so a preview of a large DEM resamples its own cells
    (as GDAL's warp does them, four times faster, and a part as the whole). `pyramid`: the band with
    overviews (ShadingCache.pyramid), whose level nearest the grid's cells GDAL reads. `metres`: what
    one of the DEM's values stands for (elevation_unit.py), by which the VRT scales its cells, not its
    nodata."""
    scaling = {"scaleParams": [[0, 1, 0, metres]]} if metres != 1 else {}
    return gdal.Translate(os.path.join(workdir, "resampled.vrt"), pyramid or dataset, format="VRT",
                          bandList=[1 if pyramid else band_index], width=grid.width, height=grid.height,
                          resampleAlg="cubic", outputType=gdal.GDT_Float32, **scaling)


def shading_space(rows, cols, bands=1):
    """(bytes at most, what) of the shading of rows x cols cells (bands > 1: the colour relief): GDAL
    writes a byte a cell and band at most (DEFLATE makes it smaller, but not always much)."""
    return bands * rows * cols, f"the {'colour relief' if bands > 1 else 'shading'} of {cols} x {rows} cells"


def grey_levels(shading, valid):
    """Shading in [0, 1] as grey levels 1..255; 0 where no data."""
    levels = (np.rint(np.clip(shading, 0.0, 1.0) * 254) + 1).astype(np.uint8)
    levels[~valid] = 0
    return levels


class ShadingWriter:
    """An 8-bit GeoTIFF written beside its destination and moved there only when complete: the grey
    shading, one band (colour.ColourWriter: the colour relief, four)."""
    BANDS = 1
    LAYOUT = []   # creation options for what the bands are

    def __init__(self, path, grid, projection, metadata):
        path = os.path.abspath(str(path))
        if os.path.splitext(path)[1].lower() not in (".tif", ".tiff"):
            raise ShadingError(f"The output {path} must be a GeoTIFF file ending in .tif.")
        folder = os.path.dirname(path)
        if not os.path.isdir(folder) or not os.access(folder, os.W_OK):
            raise ShadingError(f"The output folder {folder} does not exist or is not writable; choose "
                               "another output file.")
        self.path, self.folder = path, folder
        self.space = shading_space(grid.height, grid.width, self.BANDS)
        check_free_space(folder, *self.space)
        handle, self.partial = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".",
                                                suffix=".partial.tif", dir=folder)
        os.close(handle)
        # DEFLATE level 1: twice as fast as the default level, files 2 % larger
        self.dataset = gdal.GetDriverByName("GTiff").Create(
            self.partial, grid.width, grid.height, self.BANDS, gdal.GDT_Byte,
            ["TILED=YES", "COMPRESS=DEFLATE", "ZLEVEL=1", "PREDICTOR=2", "BIGTIFF=IF_SAFER", "NUM_THREADS=ALL_CPUS",
             *self.LAYOUT])
        self.dataset.SetGeoTransform(grid.geotransform)
        if projection:
            self.dataset.SetProjection(projection)
        self.dataset.SetMetadata(metadata)
        self.describe_bands()

    def describe_bands(self):
        self.band = self.dataset.GetRasterBand(1)
        self.band.SetNoDataValue(0)
        self.band.SetColorInterpretation(gdal.GCI_GrayIndex)
        self.band.SetDescription("shading")

    def write(self, window, shading, valid):
        """Shading in [0, 1] becomes grey levels 1..255; 0 is nodata."""
        with disk_space_checked(self.folder, *self.space):
            self.band.WriteArray(grey_levels(shading, valid), window.col, window.row)

    def commit(self):
        self.band = None
        with disk_space_checked(self.folder, *self.space):
            self.dataset.FlushCache()
        self.dataset = None
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(self.partial, 0o666 & ~umask)   # as a plain new file, not mkstemp's private 0600
        os.replace(self.partial, self.path)

    def discard(self):
        with _errors_ignored():   # closing the partial file fails where the disk is full; it goes anyway
            self.band = self.dataset = None
        for path in (self.partial, self.partial + ".aux.xml"):
            if os.path.exists(path):
                os.remove(path)
