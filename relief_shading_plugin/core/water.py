"""Water: lakes and sea from polygons, flattened before shading and drawn as one even tone.

The polygons are merged where they touch and burnt onto the shading grid once (a raster of
water-body numbers in the run's folder); each body's surface is a low percentile of the
elevations along its shore, so that a lake drawn a little too large or too small still gets its
own level. Cells inside read as that level, so the network draws flat water and calm shores.
"""
import os
import threading
from dataclasses import dataclass, field

import numpy as np
from osgeo import gdal, ogr, osr

from .errors import Cancelled, ShadingError
from .parameters import named
from .raster_io import CHUNK_ROWS, check_free_space

SHORE_PERCENTILE = 10   # of the elevations of the land cells along a body's edge: its water level
POLYGONS = {ogr.wkbPolygon, ogr.wkbMultiPolygon, ogr.wkbCurvePolygon, ogr.wkbMultiSurface, ogr.wkbUnknown}


@dataclass
class Water:
    """Water bodies on the shading grid: plain values that travel to other processes."""
    mask: str            # Int32 GeoTIFF on the grid: 0 land, i > 0 water body i
    levels: np.ndarray   # levels[i]: the surface elevation of body i (levels[0] unused)
    nodata: bool         # water comes out as nodata instead of an even tone
    _dataset: object = field(default=None, repr=False, compare=False)
    _lock: object = field(default_factory=threading.Lock, repr=False, compare=False)

    def __getstate__(self):
        return {**self.__dict__, "_dataset": None, "_lock": None}

    def __setstate__(self, state):
        self.__dict__.update(state, _lock=threading.Lock())

    def ids(self, row, col, rows, cols):
        """Body numbers of a block (one GDAL handle, so one thread at a time)."""
        with self._lock:
            if self._dataset is None:
                self._dataset = gdal.Open(self.mask)
            return self._dataset.GetRasterBand(1).ReadAsArray(col, row, cols, rows)

    def flatten(self, values, row, col):
        """Elevations of a block with the cells of water at their body's level."""
        ids = self.ids(row, col, *values.shape)
        return np.where(ids > 0, self.levels[ids], values)


def _layer(path, layer_name):
    try:
        source = gdal.OpenEx(str(path), gdal.OF_VECTOR)
    except RuntimeError as error:
        source = None
        reason = f" ({error})"
    else:
        reason = ""
    if source is None:
        raise ShadingError(f"{named('water')} {path} cannot be read as vector data{reason}. Choose polygons of "
                           "lakes or sea in a format GDAL reads, such as GeoPackage or Shapefile.")
    layer = source.GetLayerByName(layer_name) if layer_name else source.GetLayer(0)
    if layer is None:
        raise ShadingError(f"{named('water')} {path} has no layer {layer_name!r}; its layers are "
                           + ", ".join(source.GetLayer(i).GetName() for i in range(source.GetLayerCount())) + ".")
    if ogr.GT_Flatten(layer.GetGeomType()) not in POLYGONS:
        raise ShadingError(f"{named('water')} {path} holds {ogr.GeometryTypeToName(layer.GetGeomType())} "
                           "geometries, not polygons: give the outlines of lakes or sea as polygons.")
    return source, layer


def _polygons(geometry):
    """The polygons a geometry is made of (parts of multi-polygons and collections), as copies: a part
    is only a reference into its parent, gone with it."""
    kind = ogr.GT_Flatten(geometry.GetGeometryType())
    if kind == ogr.wkbPolygon:
        return [geometry.Clone()]
    if kind in (ogr.wkbMultiPolygon, ogr.wkbGeometryCollection):
        return [polygon for i in range(geometry.GetGeometryCount()) for polygon in _polygons(geometry.GetGeometryRef(i))]
    return []


def _bodies(layer, transform):
    """The water bodies: the layer's polygons in the DEM's CRS, merged where they touch or overlap, so
    that a lake drawn in several pieces is one body with one level."""
    pieces = ogr.Geometry(ogr.wkbMultiPolygon)
    for feature in layer:
        geometry = feature.GetGeometryRef()
        if geometry is None or geometry.IsEmpty():
            continue
        geometry = geometry.GetLinearGeometry() if geometry.HasCurveGeometry() else geometry.Clone()
        if transform is not None:
            geometry.Transform(transform)
        if not geometry.IsValid():
            geometry = geometry.MakeValid()
        for polygon in _polygons(geometry):
            pieces.AddGeometry(polygon)
    return _polygons(pieces.UnionCascaded()) if pieces.GetGeometryCount() else []


def memory_vectors():
    """OGR's in-memory vector driver: "MEM" from GDAL 3.11 on, which deprecates the name "Memory" (before
    3.11 "MEM" is a raster driver only, and OGR finds no such vector driver)."""
    return ogr.GetDriverByName("MEM") or ogr.GetDriverByName("Memory")


def _on_grid(layer, projection):
    """The water bodies in the DEM's CRS, numbered 1, 2, ... in a memory layer."""
    target = None
    if projection:
        target = osr.SpatialReference()
        target.ImportFromWkt(projection)
        target.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    source_srs = layer.GetSpatialRef()
    transform = None
    if target is not None and source_srs is not None:
        source_srs = source_srs.Clone()
        source_srs.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
        if not source_srs.IsSame(target):
            transform = osr.CoordinateTransformation(source_srs, target)
    memory = memory_vectors().CreateDataSource("water")
    numbered = memory.CreateLayer("water", target, ogr.wkbPolygon)
    numbered.CreateField(ogr.FieldDefn("body", ogr.OFTInteger))
    bodies = _bodies(layer, transform)
    for number, body in enumerate(bodies, 1):
        feature = ogr.Feature(numbered.GetLayerDefn())
        feature.SetField("body", number)
        feature.SetGeometry(body)
        numbered.CreateFeature(feature)
    return memory, numbered, len(bodies)


def _shore_levels(mask_band, elevations, count, cancelled):
    """The SHORE_PERCENTILE of the elevations of land cells next to each body (4 neighbours); a body
    without shore in the raster takes that percentile of its own cells. A pass over the whole raster,
    so `cancelled()` is asked at every chunk of rows."""
    bodies, heights, inside_bodies, inside_heights = [], [], [], []
    height, width = elevations.height, elevations.width
    for row in range(0, height, CHUNK_ROWS):
        if cancelled():
            raise Cancelled()
        top, bottom = max(0, row - 1), min(height, row + CHUNK_ROWS + 1)
        ids = np.pad(mask_band.ReadAsArray(0, top, width, bottom - top), 1)
        values, valid = elevations.band_values(top, 0, bottom - top, width)
        neighbour = np.maximum.reduce([ids[:-2, 1:-1], ids[2:, 1:-1], ids[1:-1, :-2], ids[1:-1, 2:]])
        ids = ids[1:-1, 1:-1]
        rows = slice(row - top, row - top + min(CHUNK_ROWS, height - row))
        shore = ((ids == 0) & (neighbour > 0) & valid)[rows]
        bodies.append(neighbour[rows][shore])
        heights.append(values[rows][shore])
        inside = ((ids > 0) & valid)[rows]
        inside_bodies.append(ids[rows][inside])
        inside_heights.append(values[rows][inside])
    levels = np.full(count + 1, np.nan)
    for body_ids, body_heights in ((inside_bodies, inside_heights), (bodies, heights)):   # shore wins
        body_ids, body_heights = np.concatenate(body_ids), np.concatenate(body_heights)
        order = np.argsort(body_ids, kind="stable")
        body_ids, body_heights = body_ids[order], body_heights[order]
        starts = np.flatnonzero(np.r_[True, body_ids[1:] != body_ids[:-1]]) if len(body_ids) else []
        for start, stop in zip(starts, list(starts[1:]) + [len(body_ids)]):
            levels[body_ids[start]] = np.percentile(body_heights[start:stop], SHORE_PERCENTILE)
    return np.where(np.isnan(levels), elevations.z_min, levels)


def burnt_water(path, layer_name, grid, projection, workdir):
    """(the mask, its bodies) of the polygons of `path` burnt onto `grid`, as Water.mask numbers them
    (an open GDAL dataset, in `workdir`); (None, 0) where no polygon meets the raster."""
    source, layer = _layer(path, layer_name)   # a layer lives only as long as its source
    memory, numbered, count = _on_grid(layer, projection)
    check_free_space(workdir, 4 * grid.width * grid.height, "the water mask")
    mask = gdal.GetDriverByName("GTiff").Create(os.path.join(workdir, "water.tif"), grid.width, grid.height, 1,
                                                gdal.GDT_Int32, ["TILED=YES", "COMPRESS=DEFLATE", "BIGTIFF=IF_SAFER"])
    mask.SetGeoTransform(grid.geotransform)
    if projection:
        mask.SetProjection(projection)
    if count:
        gdal.RasterizeLayer(mask, [1], numbered, options=["ATTRIBUTE=body"])
    if not count or mask.GetRasterBand(1).ComputeRasterMinMax(False)[1] <= 0:
        return None, 0
    return mask, count


def water_bodies(path, layer_name, nodata, grid, projection, elevations, workdir, cancelled=lambda: False):
    """Burn the polygons of `path` onto `grid` and find each body's level; None where no polygon
    meets the raster. `elevations` (raster_io.Elevations) gives the DEM's cells on the grid."""
    mask, count = burnt_water(path, layer_name, grid, projection, workdir)
    if mask is None:
        return None
    levels = _shore_levels(mask.GetRasterBand(1), elevations, count, cancelled)
    return Water(mask.GetDescription(), levels, nodata)
