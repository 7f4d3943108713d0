"""The DEM checked: opened as a raster with the band asked for and enough cells to shade, never the
file that the output would replace, and a read of its cells that fails at any point of a run (a
damaged or incomplete file, a network share gone) said in one sentence: which file, from which cell
on, and what to do."""
import contextlib
import math
import os
import re
from dataclasses import dataclass

from osgeo import gdal

from .errors import ShadingError
from .grid import SMALLEST_SHADING

CUBIC_REACH = 2        # cells of the DEM beyond a resampled cell that cubic resampling reads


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
    if min(dataset.RasterXSize, dataset.RasterYSize) < SMALLEST_SHADING:
        raise ShadingError(f"The DEM {path} has only {dataset.RasterXSize} x {dataset.RasterYSize} cells, too few to "
                           "shade: a single row or column has no slope across it; choose a DEM of at least "
                           f"{SMALLEST_SHADING} x {SMALLEST_SHADING} cells.")
    return dataset


def _same_file(a, b):
    """Whether two paths name one file: the same path spelt otherwise, a symlink or a hard link."""
    try:
        return os.path.samefile(a, b)
    except OSError:   # one of them does not exist (yet)
        return os.path.normcase(os.path.realpath(a)) == os.path.normcase(os.path.realpath(b))


def refuse_overwriting(output_path, dataset, model_paths, others=()):
    """Stop before any work if the output would replace the DEM (or a file it is made of), a model or
    another input, (what, path) each of `others`."""
    protected = [("the input DEM", path) for path in dataset.GetFileList() or []]
    protected += [("the model file", path) for path in model_paths] + list(others)
    for what, path in protected:
        if _same_file(str(output_path), path):
            raise ShadingError(f"The output {output_path} is {what} {path}: writing the shading there would "
                               "destroy it. Choose another output file.")


@dataclass(frozen=True)
class DemFile:
    """Band `band` of the DEM at `path`, of `height` x `width` cells: whose cells a failed read names."""
    path: str
    band: int
    height: int
    width: int

    @classmethod
    def of(cls, dataset, band):
        return cls(dataset.GetDescription(), band, dataset.RasterYSize, dataset.RasterXSize)

    def under(self, height, width, row, col, rows, cols):
        """(row, col, rows, cols) of the DEM's cells that a block of a height x width grid over the whole
        DEM is resampled from."""
        if (height, width) == (self.height, self.width):
            return row, col, rows, cols
        down, across = self.height / height, self.width / width
        top, left = max(0, math.floor(row * down) - CUBIC_REACH), max(0, math.floor(col * across) - CUBIC_REACH)
        bottom = min(self.height, math.ceil((row + rows) * down) + CUBIC_REACH)
        right = min(self.width, math.ceil((col + cols) * across) + CUBIC_REACH)
        return top, left, bottom - top, right - left


def _first_unreadable(dem, row, col, rows, cols):
    """((row, col), GDAL's message) of the first of the DEM's blocks in the window (row, col, rows,
    cols) that fails to read, read afresh; None where every block reads."""
    try:
        dataset = gdal.Open(dem.path)
    except RuntimeError as error:   # the file is gone
        return (row, col), str(error)
    band = dataset.GetRasterBand(dem.band)
    block_cols, block_rows = band.GetBlockSize()
    for top in range(row - row % block_rows, row + rows, block_rows):
        for left in range(col - col % block_cols, col + cols, block_cols):
            first_row, first_col = max(top, row), max(left, col)
            try:
                band.ReadAsArray(first_col, first_row, min(left + block_cols, col + cols) - first_col,
                                 min(top + block_rows, row + rows) - first_row)
            except RuntimeError as error:
                return (first_row, first_col), str(error)
    return None


def _file_of(reason, dem):
    """The file GDAL names in its message where that is another than the DEM (a file of a VRT), in words."""
    named = re.match(r"(.+?)(, band \d+)?: ", reason)
    return f" in its file {named.group(1)}" if named and os.sep in named.group(1) and named.group(1) != dem.path else ""


@contextlib.contextmanager
def reading(dem, row, col, rows, cols):
    """A read of the DEM's cells (row, col, rows, cols), in its own cells: where it fails because some
    of them cannot be read, the one sentence that names the first; another failure stays as it is.
    GDAL's own lines stay out of the log (QGIS would show them beside the sentence)."""
    gdal.PushErrorHandler("CPLQuietErrorHandler")
    try:
        yield
    except RuntimeError as error:
        unreadable = _first_unreadable(dem, row, col, rows, cols)
        if unreadable is None:
            raise
        (at_row, at_col), reason = unreadable
        raise ShadingError(f"The DEM {dem.path} cannot be read from row {at_row}, column {at_col} on"
                           f"{_file_of(reason, dem)}: the file is damaged or incomplete, or its disk went away "
                           "during the run; copy it again whole (or reconnect its disk) and shade again.") from error
    finally:
        gdal.PopErrorHandler()
