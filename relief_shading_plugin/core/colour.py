"""The colour relief (Jenny and Hurni 2006): each cell of a grey shading takes the colour table's colour
at its grey and its elevation, through a look-up table made once (a colour for every grey level and
step of elevation, so that a window is coloured by one take), and water its own colour. Written window
by window into an RGBA GeoTIFF beside its destination and moved there complete: as the window loop
shades (shade_dem with colours) or from a shading given (colour_shading).
"""
import os
import time
import weakref
from dataclasses import dataclass

import numpy as np
from osgeo import gdal, osr

from .colour_tables import GREY_LEVELS
from .dem_checks import DemFile, open_elevation, refuse_overwriting
from .elevation_unit import elevation_unit
from .errors import Cancelled, ShadingError
from .grid import native_grid, spatial_reference
from .parameter_table import WINDOW
from .parameters import named
from .plan import check_options
from .raster_io import Elevations, ShadingWriter, grey_levels, scan_area
from .space import disk_space_checked
from .water import Water, burnt_water
from .windows import Window, cut

WARP_NODATA = -1e30   # the warped DEM's cells beyond the DEM


# each table's look-up table, each cell's four bytes as one number (a window is one take), made once for
# as long as the table lives: once for all the runs of a table read once (the live view's views)
_LOOKUPS = weakref.WeakKeyDictionary()


def _packed_lookup(table):
    packed = _LOOKUPS.get(table)
    if packed is None:
        packed = _LOOKUPS[table] = table.lookup().view(np.uint32).reshape(-1)
    return packed


class Colouring:
    """A colour table (colour_tables.ColourTable) over the elevations `z_range` of a run: plain values
    that travel to other processes; each makes the table's look-up table once."""

    def __init__(self, table, z_range):
        self.table, self.z_range = table, (float(z_range[0]), float(z_range[1]))

    @property
    def metadata(self):
        return {"NEURAL_HILLSHADE_COLOURS": self.table.name,
                "NEURAL_HILLSHADE_COLOUR_Z_RANGE": f"{self.z_range[0]:.8g} {self.z_range[1]:.8g}"}

    def rgba(self, levels, elevations, water=None):
        """(rows, cols, 4) bytes of the cells of grey `levels` (bytes, 0: no data, clear) at `elevations`
        (metres, held within the range), the cells of `water` (booleans) in the table's water colour."""
        packed = _packed_lookup(self.table)
        steps = len(packed) // GREY_LEVELS
        low, high = self.z_range
        step = np.float32(elevations) - np.float32(low)
        if high > low:
            step *= np.float32((steps - 1) / (high - low))
        else:   # a flat raster takes the middle of the table
            step[...] = (steps - 1) / 2
        np.clip(step, 0, steps - 1, out=step)
        step += 0.5
        index = step.astype(np.int32)
        index *= GREY_LEVELS
        index += levels
        rgba = packed.take(index).view(np.uint8).reshape(*levels.shape, 4)
        if water is not None and self.table.water is not None:
            rgba[water] = (*self.table.water, 255)
        return rgba

    def writer(self, path, grid, projection, metadata, elevations, water=None, origin=(0, 0)):
        """The ColourWriter of a window loop's output (window_loop.write_shading)."""
        return ColourWriter(path, grid, projection, metadata, self, elevations, water, origin)


class ColourWriter(ShadingWriter):
    """The colour relief as a shading's writer: a window of shading is coloured at the elevations of
    its cells (`elevations`, read in grid cells: the output's from `origin` on) and written as RGBA,
    clear where there is no data; the cells of `water` (water.Water, or None) in the water colour."""
    BANDS = 4
    LAYOUT = ["PHOTOMETRIC=RGB", "ALPHA=YES"]

    def __init__(self, path, grid, projection, metadata, colouring, elevations, water=None, origin=(0, 0)):
        super().__init__(path, grid, projection, {**metadata, **colouring.metadata})
        self.colouring, self.elevations, self.water, self.origin = colouring, elevations, water, origin

    def describe_bands(self):
        self.band = None
        for index, (colour, name) in enumerate(((gdal.GCI_RedBand, "red"), (gdal.GCI_GreenBand, "green"),
                                                (gdal.GCI_BlueBand, "blue"), (gdal.GCI_AlphaBand, "alpha")), 1):
            self.dataset.GetRasterBand(index).SetColorInterpretation(colour)
            self.dataset.GetRasterBand(index).SetDescription(name)

    def write(self, window, shading, valid):
        self.write_levels(window, grey_levels(shading, valid), valid)

    def write_levels(self, window, levels, valid):
        """Colour and write the grey `levels` of a window of the output; `valid`: its cells with data."""
        block = (window.row + self.origin[0], window.col + self.origin[1], window.height, window.width)
        if valid.any():
            water = None if self.water is None else (self.water.ids(*block) > 0) & valid
            rgba = self.colouring.rgba(levels, self.elevations.read(*block), water)
        else:   # a window without data reads no elevation (its holes need no filling): clear
            rgba = np.zeros((window.height, window.width, 4), np.uint8)
        with disk_space_checked(self.folder, *self.space):
            self.dataset.WriteRaster(window.col, window.row, window.width, window.height, rgba, buf_pixel_space=4,
                                     buf_line_space=4 * window.width, buf_band_space=1, band_list=[1, 2, 3, 4])


class _WarpedElevations:
    """The DEM on the shading's grid, in metres (`metres` a value of the DEM): its holes filled as a shading
    run fills them (raster_io.Elevations, from its scan `scanned`), then warped where a window is read
    (a VRT, cubic as a run resamples); cells beyond the DEM or too far from its data take its lowest."""

    def __init__(self, dataset, band, scanned, grid, projection, metres, workdir):
        self.metres, self.lowest = metres, scanned[0] * metres
        self._holes = Elevations(dataset, band, DemFile.of(dataset, band), scanned, workdir)
        source = self._holes.filled.band.GetDataset() if self._holes.missing else \
            gdal.Translate(os.path.join(workdir, "band.vrt"), dataset, format="VRT", bandList=[band])
        self._vrt = gdal.Warp(os.path.join(workdir, "elevations.vrt"), source, format="VRT",
                              outputBounds=grid.bounds, width=grid.width, height=grid.height,
                              dstSRS=projection or None, resampleAlg="cubic", outputType=gdal.GDT_Float32,
                              dstNodata=WARP_NODATA)
        self._band = self._vrt.GetRasterBand(1)

    def read(self, row, col, rows, cols):
        values = self._band.ReadAsArray(col, row, cols, rows)
        return np.where(values == WARP_NODATA, self.lowest, values * np.float32(self.metres))


@dataclass
class ColourResult:
    path: str
    colours: str
    z_range: tuple
    seconds: float
    shading: object = None   # the ShadeResult of the shading made in the run, or None


def _open_shading(path):
    """The grey shading given: one band of bytes (1 darkest to 255 white, 0 no data), north up."""
    try:
        dataset = gdal.Open(str(path))
    except RuntimeError as error:
        raise ShadingError(f"{named('shading')} {path} cannot be read as a raster ({error}): give a grey shading "
                           f"such as Neural hillshade's, or leave {named('shading')} empty to shade in this run.") \
            from None
    if dataset.RasterCount != 1:
        raise ShadingError(f"{named('shading')} {path} has {dataset.RasterCount} bands, not the one of a grey "
                           f"shading: give a shading such as Neural hillshade's, or leave {named('shading')} empty "
                           "to shade in this run.")
    kind = dataset.GetRasterBand(1).DataType
    if kind != gdal.GDT_Byte:
        raise ShadingError(f"{named('shading')} {path} holds {gdal.GetDataTypeName(kind)} values, not the grey "
                           "levels of a shading (bytes, 1 darkest to 255 white, 0 no data): give a shading such as "
                           "Neural hillshade's.")
    return dataset


def _check_overlap(shading, grid, dataset):
    """Refuse a shading that does not meet the DEM (the DEM's extent taken into the shading's CRS)."""
    dem_grid, source, target = native_grid(dataset), spatial_reference(dataset), spatial_reference(shading)
    west, south, east, north = dem_grid.bounds
    if source is not None and target is not None and not source.IsSame(target):
        for srs in (source, target):
            srs.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
        west, south, east, north = osr.CoordinateTransformation(source, target).TransformBounds(
            west, south, east, north, 21)
    x_min, y_min, x_max, y_max = grid.bounds
    if not (west < x_max and x_min < east and south < y_max and y_min < north):
        raise ShadingError(f"{named('shading')} {shading.GetDescription()} does not overlap the DEM "
                           f"{dataset.GetDescription()}: give the shading of this DEM, or leave {named('shading')} "
                           "empty to shade the DEM in this run.")


def _water(options, grid, projection, workdir):
    if options.water is None:
        return None
    mask, _ = burnt_water(options.water, options.water_layer, grid, projection, workdir)
    return None if mask is None else Water(mask.GetDescription(), np.zeros(1), options.water_nodata)


def colour_shading(shading_path, input_path, output_path, table, options, report, workdir, target=None):
    """Colour the grey shading at `shading_path` with `table` (a ColourTable) at the elevations of band
    `options.band` of the DEM at `input_path` (warped onto the shading's grid), into an RGBA GeoTIFF at
    `output_path` (written at `target` instead where given, for the caller to move there); `options`
    (ShadeOptions, checked as a run checks them): the band, Z_FACTOR, Z_MIN and Z_MAX, the water.
    Temporary files go into `workdir`. Returns a ColourResult."""
    started = time.perf_counter()
    shading = _open_shading(shading_path)
    dataset = open_elevation(input_path, options.band)
    refuse_overwriting(output_path, dataset, [], [("the shading", shading_path)])
    check_options(options)
    grid = native_grid(shading)
    _check_overlap(shading, grid, dataset)
    unit = elevation_unit(dataset, options.band, options.z_factor)
    scanned = scan_area(dataset, options.band, Window(0, 0, dataset.RasterYSize, dataset.RasterXSize))
    elevations = _WarpedElevations(dataset, options.band, scanned, grid, shading.GetProjection(), unit.metres,
                                   workdir)
    z_min, z_max, _ = unit.in_metres(scanned, report)   # Z_MIN and Z_MAX, or as a run scans the DEM
    colouring = Colouring(table, (z_min, z_max) if options.z_min is None else (options.z_min, options.z_max))
    water = _water(options, grid, shading.GetProjection(), workdir)
    writer = colouring.writer(target or output_path, grid, shading.GetProjection(), shading.GetMetadata(),
                              elevations, water)
    try:
        windows = cut(Window(0, 0, grid.height, grid.width), WINDOW)
        for done, window in enumerate(windows, 1):
            if report.cancelled():
                raise Cancelled()
            levels = shading.GetRasterBand(1).ReadAsArray(window.col, window.row, window.width, window.height)
            valid = levels > 0
            if water is not None:   # water has data, unless it is to be no data
                ids = water.ids(window.row, window.col, window.height, window.width) > 0
                valid = valid & ~ids if water.nodata else valid | ids
            writer.write_levels(window, np.where(valid, levels, 0).astype(np.uint8), valid)
            report.progress(done / len(windows))
        writer.commit()
    except BaseException:
        writer.discard()
        raise
    seconds = time.perf_counter() - started
    report.info(f"Coloured {grid.width} x {grid.height} cells with {table.name} over elevations "
                f"{colouring.z_range[0]:.5g} to {colouring.z_range[1]:.5g} in {seconds:.2f} s"
                + ("." if target else f"; wrote {writer.path}."))
    return ColourResult(writer.path, table.name, colouring.z_range, seconds)
