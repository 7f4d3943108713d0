"""Polygons of a DEM's water, derived from the DEM itself: its flat cells below a level, polygonised.

Lakes and sea are the flattest, lowest land of a DEM; their outline, as gdal_polygonize draws it, is
what a user would take from a lake layer. Used by the tests and the README's pictures.
"""
import numpy as np
from osgeo import gdal, ogr
from scipy import ndimage

gdal.UseExceptions()
ogr.UseExceptions()

INTERLAKEN_LAKES = {"below": 566.0, "min_cells": 400}    # Lake Thun (558 m) and Lake Brienz (564 m)
KATTEGAT_SEA = {"below": 0.5, "min_cells": 400}


def water_polygons(dem, path, below, min_cells, max_rise=0.5):
    """Write to `path` (GeoPackage) polygons of the connected areas of at least `min_cells` cells that
    lie below `below` metres and rise at most `max_rise` metres to a neighbour; returns `path`."""
    source = gdal.Open(dem)
    z = source.GetRasterBand(1).ReadAsArray().astype(float)
    rise = np.maximum(*(np.abs(gradient) for gradient in np.gradient(z)))
    labels, count = ndimage.label((z < below) & (rise <= max_rise))
    sizes = ndimage.sum(np.ones_like(z), labels, range(1, count + 1))
    keep = np.isin(labels, 1 + np.flatnonzero(sizes >= min_cells)).astype(np.uint8)
    mask = gdal.GetDriverByName("MEM").Create("", source.RasterXSize, source.RasterYSize, 1, gdal.GDT_Byte)
    mask.SetGeoTransform(source.GetGeoTransform())
    mask.SetProjection(source.GetProjection())
    mask.GetRasterBand(1).WriteArray(keep)
    out = ogr.GetDriverByName("GPKG").CreateDataSource(path)
    layer = out.CreateLayer("water", source.GetSpatialRef(), ogr.wkbPolygon)
    layer.CreateField(ogr.FieldDefn("water", ogr.OFTInteger))
    gdal.Polygonize(mask.GetRasterBand(1), mask.GetRasterBand(1), layer, 0)
    out = None
    return path
