"""Grids and cell sizes on the ground, for projected, geographic and unreferenced rasters."""
import math
from dataclasses import dataclass

from osgeo import osr

from .errors import ShadingError
from .parameters import named
from .scale import scale_for_cell_size

SQUARE_TOLERANCE = 0.01   # cells whose ground sides differ by less than 1 % count as square
SMALLEST_SHADING = 2      # cells a side: the fewest that have a slope across them


@dataclass(frozen=True)
class Grid:
    """A north-up grid: top-left corner, cell sides in CRS units, size in cells."""
    x0: float
    y0: float
    cell_x: float
    cell_y: float
    width: int
    height: int

    @property
    def geotransform(self):
        return (self.x0, self.cell_x, 0.0, self.y0, 0.0, -self.cell_y)

    @property
    def bounds(self):
        """(min x, min y, max x, max y)"""
        return (self.x0, self.y0 - self.height * self.cell_y, self.x0 + self.width * self.cell_x, self.y0)


@dataclass(frozen=True)
class GroundCells:
    """How large a raster's cells are on the ground."""
    x_m: float
    y_m: float
    crs_kind: str   # "projected", "geographic" or "none" (then the sizes are in unknown units)


def native_grid(dataset):
    x0, dx, rx, y0, ry, dy = dataset.GetGeoTransform()
    if rx or ry:
        raise ShadingError("The raster has a rotated or sheared geotransform; warp it to a north-up grid "
                           "first (Raster > Projections > Warp).")
    if dy > 0:   # a south-up raster: describe it from its top-left corner
        raise ShadingError("The raster's rows run south to north; flip it to north-up first "
                           "(gdalwarp or Raster > Projections > Warp).")
    return Grid(x0, y0, dx, -dy, dataset.RasterXSize, dataset.RasterYSize)


def spatial_reference(dataset):
    wkt = dataset.GetProjection()
    if not wkt:
        return None
    srs = osr.SpatialReference()
    srs.ImportFromWkt(wkt)
    return srs


def ground_cells(dataset):
    """Cell sides in metres: geodesic (pyproj) for a geographic CRS, linear units for a projected one."""
    grid, srs = native_grid(dataset), spatial_reference(dataset)
    if srs is None:
        return GroundCells(grid.cell_x, grid.cell_y, "none")
    if srs.IsGeographic():
        from pyproj import CRS
        geod = CRS.from_wkt(srs.ExportToWkt()).get_geod()
        x_min, y_min, x_max, y_max = grid.bounds
        lon, lat = (x_min + x_max) / 2, (y_min + y_max) / 2
        east = geod.inv(lon - grid.cell_x / 2, lat, lon + grid.cell_x / 2, lat)[2]
        north = geod.inv(lon, lat - grid.cell_y / 2, lon, lat + grid.cell_y / 2)[2]
        return GroundCells(east, north, "geographic")
    metres_per_unit = srs.GetLinearUnits()
    return GroundCells(grid.cell_x * metres_per_unit, grid.cell_y * metres_per_unit, "projected")


def shading_grid(native, cells, cell_size_m=None):
    """The grid to shade on: square ground cells of `cell_size_m` (positive; default: the finer native side).

    It covers exactly the native extent, so the number of cells is rounded and the cell side may
    differ from the request by a fraction of a cell over the whole raster. Returns the native grid
    itself when its cells are already square and no cell size is asked for.
    """
    square = abs(cells.x_m - cells.y_m) <= SQUARE_TOLERANCE * max(cells.x_m, cells.y_m)
    if cell_size_m is None:
        if square:
            return native
        cell_size_m = min(cells.x_m, cells.y_m)
    width_m, height_m = _ground_extent(native, cells)
    columns = max(1, int(round(width_m / cell_size_m)))
    rows = max(1, int(round(height_m / cell_size_m)))
    if columns == native.width and rows == native.height:
        return native
    return Grid(native.x0, native.y0, native.cell_x * native.width / columns,
                native.cell_y * native.height / rows, columns, rows)


def _ground_extent(native, cells):
    """(width, height) of a raster on the ground, in metres."""
    return native.width * cells.x_m, native.height * cells.y_m


def _coarsest_cell_size(native, cells, cells_a_side):
    """The coarsest cell size in metres at which the shading grid keeps `cells_a_side` cells along the
    raster's shorter side."""
    return min(_ground_extent(native, cells)) / cells_a_side


def refuse_too_coarse(grid, native, cells, cell_size, map_scale):
    """Refuse cells so coarse that the shading `grid` has fewer than SMALLEST_SHADING cells a side,
    naming the coarsest CELL_SIZE (or MAP_SCALE, where it chose the cells of `cell_size` m) that the
    network shades."""
    if min(grid.width, grid.height) >= SMALLEST_SHADING:
        return
    coarsest = _coarsest_cell_size(native, cells, SMALLEST_SHADING)
    smallest = shading_grid(native, cells, coarsest)
    if map_scale is None:
        asked, fix = f"{named('cell_size')} {cell_size:.6g} m shades", f"{named('cell_size')} {coarsest:.4g} m"
    else:
        asked = f"{named('map_scale')} 1:{map_scale:,.0f} asks for cells of {cell_size:.6g} m, which shade"
        fix = f"{named('map_scale')} 1:{scale_for_cell_size(coarsest):,.0f}"
    raise ShadingError(f"{asked} the DEM on only {grid.width} x {grid.height} cells, too few for the network: its "
                       f"smallest shading of this DEM is {smallest.width} x {smallest.height} cells (at least "
                       f"{SMALLEST_SHADING} a side), at {fix}; choose at most that.")


def metres_per_cell(grid, native, cells):
    """Ground side of a shading-grid cell (its two sides agree to within SQUARE_TOLERANCE)."""
    return math.sqrt(grid.cell_x / native.cell_x * cells.x_m * grid.cell_y / native.cell_y * cells.y_m)
