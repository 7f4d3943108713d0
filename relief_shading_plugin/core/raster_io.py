"""GDAL input and output: the elevation raster to shade and the 8-bit shading written safely."""
import contextlib
import os
import shutil
import tempfile
import threading
import traceback

import numpy as np
from osgeo import gdal

from .errors import ShadingError

CHUNK_ROWS = 512   # rows per read when scanning the whole raster
FILL_DISTANCE = 256   # cells: at least the context a tile sees beyond its output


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
    previous = gdal.GetUseExceptions()
    gdal.DontUseExceptions()
    gdal.PushErrorHandler("CPLQuietErrorHandler")
    try:
        yield
    finally:
        gdal.PopErrorHandler()
        if previous:
            gdal.UseExceptions()


def check_free_space(folder, needed, what):
    """Stop, in one line, where `folder` has less than `needed` bytes free for `what`: before the work
    where the size is known, and when a write fails (a full disk is why, or the error stays GDAL's)."""
    free = shutil.disk_usage(folder).free
    if free < needed:
        raise ShadingError(f"Not enough space in {folder}: {what} needs up to {needed / 1e6:.1f} MB there and "
                           f"{free / 1e6:.1f} MB are free. Free some space or choose a folder on another disk.")


def open_elevation(path, band_index):
    try:
        dataset = gdal.Open(str(path))
    except RuntimeError as error:
        raise ShadingError(f"The input {path} cannot be read as a raster ({error}). Choose a DEM in a "
                           "format GDAL reads, such as GeoTIFF.") from error
    if dataset is None or dataset.RasterCount == 0:
        raise ShadingError(f"The input {path} is not a raster with bands. Choose a DEM.")
    if not 1 <= band_index <= dataset.RasterCount:
        raise ShadingError(f"The input has {dataset.RasterCount} band(s); band {band_index} does not exist. "
                           f"Choose a band from 1 to {dataset.RasterCount}.")
    return dataset


def _same_file(a, b):
    """Whether two paths name one file: the same path spelt otherwise, a symlink or a hard link."""
    try:
        return os.path.samefile(a, b)
    except OSError:   # one of them does not exist (yet)
        return os.path.normcase(os.path.realpath(a)) == os.path.normcase(os.path.realpath(b))


def refuse_overwriting(output_path, dataset, model_paths):
    """Stop before any work if the output would replace the DEM (or a file it is made of) or a model."""
    protected = [("the input DEM", path) for path in dataset.GetFileList() or []]
    protected += [("the model file", path) for path in model_paths]
    for what, path in protected:
        if _same_file(str(output_path), path):
            raise ShadingError(f"The output {output_path} is {what} {path}: writing the shading there would "
                               "destroy it. Choose another output file.")


class Elevations:
    """The DEM on the shading grid: elevations with holes filled, and which cells hold data. Blocks are
    read by the thread that prepares tiles and by the one that writes windows; GDAL lets one thread at
    a time use a dataset, hence the lock."""

    def __init__(self, dataset, band_index, workdir, water=None):
        self._lock = threading.Lock()
        self._keep = [dataset]
        self.water = water   # water.Water, whose cells read as their body's level
        self.band = dataset.GetRasterBand(band_index)
        self.height, self.width = dataset.RasterYSize, dataset.RasterXSize
        self.z_min, self.z_max, self.missing = self._range()
        if not np.isfinite(self.z_min):
            raise ShadingError("The raster holds no data: every cell is nodata. Check the band and its "
                               "nodata value.")
        self.filled = self.band
        if self.missing:
            self.filled = self._fill(dataset, band_index, workdir)

    def _chunks(self):
        for row in range(0, self.height, CHUNK_ROWS):
            yield row, min(CHUNK_ROWS, self.height - row)

    def _read(self, band, row, col, rows, cols):
        values = band.ReadAsArray(col, row, cols, rows).astype(np.float64)
        valid = band.GetMaskBand().ReadAsArray(col, row, cols, rows) > 0
        return values, valid & np.isfinite(values)

    def _range(self):
        z_min, z_max, missing = np.inf, -np.inf, 0
        for row, rows in self._chunks():
            values, valid = self._read(self.band, row, 0, rows, self.width)
            missing += int(valid.size - valid.sum())
            if valid.any():
                z_min, z_max = min(z_min, values[valid].min()), max(z_max, values[valid].max())
        return float(z_min), float(z_max), missing

    def _fill(self, dataset, band_index, workdir):
        """Interpolate into holes, so that coastlines and gaps do not shade as cliffs."""
        path = os.path.join(workdir, "filled.tif")
        check_free_space(workdir, 4 * self.width * self.height, "the DEM's copy with its holes filled")
        copy = gdal.Translate(path, dataset, bandList=[band_index], outputType=gdal.GDT_Float32,
                              creationOptions=["TILED=YES", "BIGTIFF=IF_SAFER"])
        gdal.FillNodata(copy.GetRasterBand(1), None, FILL_DISTANCE, 0)
        self._keep.append(copy)
        return copy.GetRasterBand(1)

    def read(self, row, col, rows, cols):
        """Elevations of a block as the network sees them: holes filled (cells too far from any data
        take the lowest elevation), water flat."""
        with self._lock:
            if not self.missing:
                values = self.band.ReadAsArray(col, row, cols, rows).astype(np.float64)
            else:
                values, valid = self._read(self.filled, row, col, rows, cols)
                values[~valid] = self.z_min
        return values if self.water is None else self.water.flatten(values, row, col)

    def band_values(self, row, col, rows, cols):
        """The DEM's own elevations of a block, and which of them hold data."""
        with self._lock:
            return self._read(self.band, row, col, rows, cols)

    def valid(self, row, col, rows, cols):
        if not self.missing:
            return np.ones((rows, cols), bool)
        return self.band_values(row, col, rows, cols)[1]


class _RegionBand:
    """A band read with its cells shifted: cell (r, c) is the band's (r - row, c - col). So a copy of a
    region of a raster reads in the whole raster's cells (row, col: the region's corner), and an area
    of a raster reads as a band of its own (minus the area's corner). Cells beyond the band fail to
    read (GDAL: access window out of range), never return other cells."""

    def __init__(self, band, row, col):
        self.band, self.row, self.col = band, row, col

    def ReadAsArray(self, col, row, cols, rows):  # noqa: N802 (GDAL's names, as Elevations reads bands)
        return self.band.ReadAsArray(col - self.col, row - self.row, cols, rows)

    def GetMaskBand(self):  # noqa: N802
        return _RegionBand(self.band.GetMaskBand(), self.row, self.col)


class PlannedElevations(Elevations):
    """Elevations as a process that shades one area sees them: lowest, highest and nodata cells from
    the plan's one scan of the whole raster (`scanned`), and holes filled only around `region` (a
    Window of the cells read; None: nothing is read, as in planning), in `workdir`. GDAL's fill looks
    at most FILL_DISTANCE cells away along rows and columns, so filling the region grown by that much
    gives its cells the values that the fill of the whole raster gives them."""

    def __init__(self, dataset, band_index, scanned, region=None, workdir=None, water=None):
        self._scanned, self._region = scanned, region
        super().__init__(dataset, band_index, workdir, water)

    def _range(self):
        return self._scanned

    def _fill(self, dataset, band_index, workdir):
        if self._region is None:
            return None
        region = self._region
        top, left = max(0, region.row - FILL_DISTANCE), max(0, region.col - FILL_DISTANCE)
        bottom = min(self.height, region.row + region.height + FILL_DISTANCE)
        right = min(self.width, region.col + region.width + FILL_DISTANCE)
        view = gdal.Translate("", dataset, format="VRT", bandList=[band_index],
                              srcWin=[left, top, right - left, bottom - top])
        self._keep.append(view)
        return _RegionBand(super()._fill(view, 1, workdir), top, left)


class _AreaScan(Elevations):
    """Planning's scan (Elevations._range) of one area of a band, read as a band of its own. It only
    scans: an area may lack data where the raster does not, and it fills nothing."""

    def __init__(self, band, area):   # not the base's, which would refuse an area without data
        self.band = _RegionBand(band, -area.row, -area.col)
        self.height, self.width = area.height, area.width


def scan_area(dataset, band_index, area):
    """(lowest, highest elevation, nodata cells) of the cells of `area` (a Window). The scan of a whole
    raster, split into areas, is their lowest lowest, highest highest and summed nodata cells."""
    return _AreaScan(dataset.GetRasterBand(band_index), area)._range()


def resampled(dataset, band_index, grid, workdir, pyramid=None):
    """The band resampled (cubic) onto `grid`, which covers the same extent in the same CRS, as a VRT:
    only the cells that are read get resampled, so a preview of a large DEM resamples its own cells
    (as GDAL's warp does them, four times faster, and a part as the whole). `pyramid`: the band with
    overviews (ShadingCache.pyramid), whose level nearest the grid's cells GDAL reads."""
    return gdal.Translate(os.path.join(workdir, "resampled.vrt"), pyramid or dataset, format="VRT",
                          bandList=[1 if pyramid else band_index], width=grid.width, height=grid.height,
                          resampleAlg="cubic", outputType=gdal.GDT_Float32)


class ShadingWriter:
    """An 8-bit GeoTIFF written beside its destination and moved there only when complete."""

    def __init__(self, path, grid, projection, metadata):
        path = os.path.abspath(str(path))
        if os.path.splitext(path)[1].lower() not in (".tif", ".tiff"):
            raise ShadingError(f"The output {path} must be a GeoTIFF file ending in .tif.")
        folder = os.path.dirname(path)
        if not os.path.isdir(folder) or not os.access(folder, os.W_OK):
            raise ShadingError(f"The output folder {folder} does not exist or is not writable; choose "
                               "another output file.")
        self.path, self.folder = path, folder
        # what GDAL writes at most: one byte a cell (DEFLATE makes it smaller, but not always much)
        self.space = (grid.width * grid.height, f"the shading of {grid.width} x {grid.height} cells")
        check_free_space(folder, *self.space)
        handle, self.partial = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".",
                                                suffix=".partial.tif", dir=folder)
        os.close(handle)
        # DEFLATE level 1: twice as fast as the default level, files 2 % larger
        self.dataset = gdal.GetDriverByName("GTiff").Create(
            self.partial, grid.width, grid.height, 1, gdal.GDT_Byte,
            ["TILED=YES", "COMPRESS=DEFLATE", "ZLEVEL=1", "PREDICTOR=2", "BIGTIFF=IF_SAFER", "NUM_THREADS=ALL_CPUS"])
        self.dataset.SetGeoTransform(grid.geotransform)
        if projection:
            self.dataset.SetProjection(projection)
        self.dataset.SetMetadata(metadata)
        self.band = self.dataset.GetRasterBand(1)
        self.band.SetNoDataValue(0)
        self.band.SetColorInterpretation(gdal.GCI_GrayIndex)
        self.band.SetDescription("shading")

    def write(self, window, shading, valid):
        """Shading in [0, 1] becomes grey levels 1..255; 0 is nodata."""
        levels = (np.rint(np.clip(shading, 0.0, 1.0) * 254) + 1).astype(np.uint8)
        levels[~valid] = 0
        with self._disk_full():
            self.band.WriteArray(levels, window.col, window.row)

    @contextlib.contextmanager
    def _disk_full(self):
        try:
            yield
        except RuntimeError as error:
            traceback.clear_frames(error.__traceback__)   # GDAL's frames hold the dataset: discard() closes it
            check_free_space(self.folder, *self.space)
            raise

    def commit(self):
        self.band = None
        with self._disk_full():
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
