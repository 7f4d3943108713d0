"""A small valley with a lake, and polygons drawn in its cells: the DEM and WATER of tests that need
every level known."""
import numpy as np
from osgeo import ogr, osr

from rasters import write_dem

ogr.UseExceptions()
osr.UseExceptions()

CELL = 30.0   # metres, the side of a cell
LAKE = (slice(40, 80), slice(40, 80))   # rows and columns of the lake


def valley(tmp_path, holes=None):
    """A valley 120 x 120 cells with a lake in the middle whose shore climbs from 150 to about 250 m;
    nodata (-9999) in the cells `holes` (rows, columns)."""
    rows, cols = np.mgrid[0:120, 0:120]
    z = 150 + 0.8 * np.abs(cols - 60) + 0.3 * rows + 5 * np.sin(rows / 3) * np.cos(cols / 4)
    z[LAKE] = 140 + 0.01 * rows[LAKE]   # the lake bed in the DEM, below its surface
    if holes:
        z[holes] = -9999
    return write_dem(tmp_path / "dem.tif", z, nodata=-9999 if holes else None), z


def box(row0, row1, col0, col1):
    """The polygon of cells rows [row0, row1) x cols [col0, col1) of the DEM (north-up, 30 m cells at 0, 0)."""
    ring = ogr.Geometry(ogr.wkbLinearRing)
    for x, y in ((col0, row0), (col1, row0), (col1, row1), (col0, row1), (col0, row0)):
        ring.AddPoint_2D(x * CELL, -y * CELL)
    polygon = ogr.Geometry(ogr.wkbPolygon)
    polygon.AddGeometry(ring)
    return polygon


def polygons(tmp_path, shapes, epsg=32611, name="water", geometry=ogr.wkbPolygon):
    path = str(tmp_path / f"{name}.gpkg")
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(epsg)
    source = ogr.GetDriverByName("GPKG").CreateDataSource(path)
    layer = source.CreateLayer(name, srs, geometry)
    for shape in shapes:
        feature = ogr.Feature(layer.GetLayerDefn())
        if shape is not None:
            feature.SetGeometry(shape)
        layer.CreateFeature(feature)
    source = None
    return path
