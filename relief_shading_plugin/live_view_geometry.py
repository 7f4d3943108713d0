"""What a live view shades: the canvas's extent in the DEM's CRS, clipped to the DEM, on cells as large
on the ground as the canvas's pixels, never finer than the DEM's own. The arithmetic (view_cells) is
plain; canvas_view reads it from QGIS's map settings and the DEM layer."""
from dataclasses import dataclass

from qgis.core import (Qgis, QgsCoordinateTransform, QgsCsException, QgsDistanceArea, QgsPointXY,
                       QgsUnitTypes)

# QGIS 3.30 moved the distance units to Qgis; QGIS 4 drops the old names
METRES = Qgis.DistanceUnit.Meters if hasattr(Qgis, "DistanceUnit") else QgsUnitTypes.DistanceUnit.DistanceMeters


@dataclass(frozen=True)
class View:
    extent: tuple        # (x min, y min, x max, y max) in the DEM's CRS: EXTENT
    cell_size: float     # metres: CELL_SIZE


class OutsideTheDem(Exception):
    """The canvas shows no part of the DEM (or cannot be put into its CRS)."""


def view_cells(canvas_extent, pixels, dem_bounds, dem_cell, metres_per_unit):
    """The View of a canvas showing `canvas_extent` (x min, y min, x max, y max, in the DEM's CRS) on
    `pixels` (columns, rows), for a DEM covering `dem_bounds` with cells of `dem_cell` (x, y, in its CRS
    units), `metres_per_unit` (x, y) measured as the core measures the DEM's cells. A pixel's ground
    size is the finer of its two sides, so that the view is never coarser than the screen."""
    x_min, y_min, x_max, y_max = canvas_extent
    clipped = (max(x_min, dem_bounds[0]), max(y_min, dem_bounds[1]),
               min(x_max, dem_bounds[2]), min(y_max, dem_bounds[3]))
    if not (clipped[0] < clipped[2] and clipped[1] < clipped[3]):
        raise OutsideTheDem("The map shows no part of the elevation layer: pan or zoom to it.")
    pixel_m = min((x_max - x_min) / pixels[0] * metres_per_unit[0], (y_max - y_min) / pixels[1] * metres_per_unit[1])
    dem_m = min(dem_cell[0] * metres_per_unit[0], dem_cell[1] * metres_per_unit[1])
    return View(clipped, max(pixel_m, dem_m))


def metres_per_unit(dem, context):
    """(x, y) metres per unit of the DEM's CRS, as the core measures cells: a projected CRS's linear unit,
    geodesic at the DEM's centre for a geographic one, 1 for a DEM without CRS."""
    crs = dem.crs()
    if not crs.isValid():
        return 1.0, 1.0
    if not crs.isGeographic():
        factor = QgsUnitTypes.fromUnitToUnitFactor(crs.mapUnits(), METRES)
        return factor, factor
    geodesic = QgsDistanceArea()
    geodesic.setSourceCrs(crs, context)
    geodesic.setEllipsoid(crs.ellipsoidAcronym() or "WGS84")
    centre, dx, dy = dem.extent().center(), dem.rasterUnitsPerPixelX(), dem.rasterUnitsPerPixelY()
    x, y = centre.x(), centre.y()
    east = geodesic.measureLine(QgsPointXY(x - dx / 2, y), QgsPointXY(x + dx / 2, y))
    north = geodesic.measureLine(QgsPointXY(x, y - dy / 2), QgsPointXY(x, y + dy / 2))
    return east / dx, north / dy


def rectangle_bounds(rectangle):
    return (rectangle.xMinimum(), rectangle.yMinimum(), rectangle.xMaximum(), rectangle.yMaximum())


def canvas_view(settings, dem, context):
    """The View of what the map settings (a canvas's mapSettings()) show of the raster layer `dem`, with
    the project's transform `context`. Raises OutsideTheDem."""
    transform = QgsCoordinateTransform(settings.destinationCrs(), dem.crs(), context)
    try:
        extent = transform.transformBoundingBox(settings.visibleExtent())
    except QgsCsException as error:
        raise OutsideTheDem(f"The map's extent cannot be put into the elevation layer's CRS ({error}).") from error
    size = settings.outputSize()
    return view_cells(rectangle_bounds(extent), (size.width(), size.height()), rectangle_bounds(dem.extent()),
                      (dem.rasterUnitsPerPixelX(), dem.rasterUnitsPerPixelY()), metres_per_unit(dem, context))
