"""What a live view shades (relief_shading_plugin/live_view_geometry.py), without a desktop: the canvas's
extent in the DEM's CRS clipped to the DEM, on cells as large on the ground as the canvas's pixels and
never finer than the DEM's, measured as the core measures the DEM's cells."""
import pytest
from pyproj import Geod
from qgis.core import (QgsCoordinateReferenceSystem, QgsCoordinateTransform, QgsMapSettings, QgsProject,
                       QgsRasterLayer, QgsRectangle)
from qgis.PyQt.QtCore import QSize

from rasters import dem
from relief_shading_plugin.live_view_geometry import OutsideTheDem, canvas_view, view_cells

DEM_BOUNDS = (0.0, 0.0, 3000.0, 1500.0)   # 100 x 50 cells of 30 m


def test_a_canvas_larger_than_the_dem_shades_the_dem_on_cells_of_its_pixels():
    view = view_cells((-1000.0, -500.0, 5000.0, 2500.0), (100, 50), DEM_BOUNDS, (30.0, 30.0), (1.0, 1.0))
    assert view.extent == DEM_BOUNDS
    assert view.cell_size == 60.0   # 6000 m over 100 pixels


def test_a_canvas_inside_the_dem_is_shaded_as_it_is():
    view = view_cells((600.0, 300.0, 2400.0, 1200.0), (20, 10), DEM_BOUNDS, (30.0, 30.0), (1.0, 1.0))
    assert view.extent == (600.0, 300.0, 2400.0, 1200.0)
    assert view.cell_size == 90.0


def test_zoomed_in_beyond_the_dems_cells_the_view_keeps_the_dems_cells():
    view = view_cells((1000.0, 500.0, 1100.0, 570.0), (1000, 700), DEM_BOUNDS, (30.0, 30.0), (1.0, 1.0))
    assert view.cell_size == 30.0


def test_cells_are_ground_metres_and_the_finer_side_of_a_pixel_counts():
    # a CRS in feet; pixels 10 x 8 units on the DEM's CRS, after the canvas's CRS was put into it
    view = view_cells((0.0, 0.0, 1000.0, 400.0), (100, 50), (0.0, 0.0, 1e4, 1e4), (1.0, 1.0), (0.3048, 0.3048))
    assert view.cell_size == pytest.approx(8 * 0.3048)
    # degrees: a degree east is shorter than a degree north away from the equator
    view = view_cells((0.0, 0.0, 1.0, 1.0), (100, 100), (0.0, 0.0, 2.0, 2.0), (1e-4, 1e-4), (78_000.0, 111_000.0))
    assert view.cell_size == 780.0


def test_a_canvas_beside_the_dem_says_so():
    with pytest.raises(OutsideTheDem, match="shows no part of the elevation layer"):
        view_cells((4000.0, 0.0, 5000.0, 1000.0), (100, 100), DEM_BOUNDS, (30.0, 30.0), (1.0, 1.0))


def settings_of(crs, extent, pixels):
    settings = QgsMapSettings()
    settings.setDestinationCrs(crs)
    settings.setOutputSize(QSize(*pixels))
    settings.setExtent(extent)
    return settings


def test_a_canvas_in_another_crs_is_put_into_the_dems():
    layer = QgsRasterLayer(dem("san_gabriel_mountains_30m"), "DEM")   # UTM 11N, 1197 x 643 cells of 30 m
    context = QgsProject.instance().transformContext()
    own = canvas_view(settings_of(layer.crs(), layer.extent(), (600, 300)), layer, context)
    # the map keeps its pixels square: the DEM's 643 rows fill the 300 pixels, its columns leave a margin
    assert own.cell_size == pytest.approx(643 * 30 / 300)
    assert own.extent == pytest.approx((layer.extent().xMinimum(), layer.extent().yMinimum(),
                                        layer.extent().xMaximum(), layer.extent().yMaximum()))
    # the same ground seen in Web Mercator, whose metres are 1 / cos(34.2 degrees) = 1.21 ground metres
    mercator = QgsCoordinateReferenceSystem("EPSG:3857")
    extent = QgsCoordinateTransform(layer.crs(), mercator, context).transformBoundingBox(layer.extent())
    seen = canvas_view(settings_of(mercator, extent, (600, 300)), layer, context)
    # ground metres of the DEM, not Mercator's (21 % more); within the few % that the bounding boxes of
    # the grid turned into Mercator and back add
    assert seen.cell_size == pytest.approx(own.cell_size, rel=0.05)
    assert seen.extent == pytest.approx(own.extent)   # clipped to the DEM


def test_a_geographic_dems_cells_are_measured_on_the_ellipsoid():
    layer = QgsRasterLayer(dem("gabon_tropical_hills_3arcsec"), "DEM")   # 3" cells near the equator
    extent, cell = layer.extent(), layer.rasterUnitsPerPixelX()
    centre = extent.center()
    middle = QgsRectangle(centre.x() - 50 * cell, centre.y() - 50 * cell, centre.x() + 50 * cell, centre.y() + 50 * cell)
    view = canvas_view(settings_of(layer.crs(), middle, (100, 100)), layer, QgsProject.instance().transformContext())
    geod = Geod(ellps="WGS84")
    east = geod.inv(centre.x() - cell / 2, centre.y(), centre.x() + cell / 2, centre.y())[2]
    north = geod.inv(centre.x(), centre.y() - cell / 2, centre.x(), centre.y() + cell / 2)[2]
    assert view.cell_size == pytest.approx(min(east, north), rel=1e-6)   # the DEM's cells, at its own zoom
