"""A DEM and a manual relief of the same area -> arrays on one grid, ready for training.

The grid is in the DEM's CRS at a chosen cell size, aligned to multiples of it, covering the
train and validation regions. The DEM is resampled cubic, the relief averaged (the manual
relief is finer than the training cells) and scaled to [0, 1]. Regions are bounding boxes
(xmin, ymin, xmax, ymax) or WKT polygons in the DEM's CRS and become boolean masks.

All of training's GDAL is here (and in the sheets that read and write GeoTIFFs): the softened
copies of a DEM, gdaldem's baselines and GeoTIFFs written too. What the training loop imports is
GDAL-free, so that it runs from an arrays file (training/arrays.py) where GDAL is not installed.
"""
import numpy as np
from osgeo import gdal, ogr, osr

from relief_shading_plugin.core.errors import ShadingError
from training.pairs import Pair
from training.validate import strip_window

gdal.UseExceptions()
ogr.UseExceptions()
osr.UseExceptions()
NODATA = -9999.0


def open_single_band(path, what):
    try:
        ds = gdal.Open(path)
    except RuntimeError as e:
        raise ShadingError(f"The {what} {path} cannot be read: {e}") from None
    if ds.RasterCount != 1:
        raise ShadingError(f"The {what} {path} has {ds.RasterCount} bands; it must have exactly one.")
    if not ds.GetProjection():
        raise ShadingError(f"The {what} {path} has no CRS; georeference it first.")
    return ds


def bounds_in(ds, srs):
    """Extent (xmin, ymin, xmax, ymax) of a raster in another CRS."""
    gt = ds.GetGeoTransform()
    xmin, ymax = gt[0], gt[3]
    xmax, ymin = xmin + gt[1] * ds.RasterXSize, ymax + gt[5] * ds.RasterYSize
    source = osr.SpatialReference(wkt=ds.GetProjection())
    if source.IsSame(srs):
        return xmin, ymin, xmax, ymax
    for s in (source, srs):
        s.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    return osr.CoordinateTransformation(source, srs).TransformBounds(xmin, ymin, xmax, ymax, 21)


def region_geometry(region):
    if isinstance(region, str):
        try:
            geometry = ogr.CreateGeometryFromWkt(region)
        except RuntimeError as e:
            raise ShadingError(f"The region {region[:60]!r} is not valid WKT: {e}") from None
    else:
        xmin, ymin, xmax, ymax = map(float, region)
        if xmin >= xmax or ymin >= ymax:
            raise ShadingError(f"The bounding box {region} must be xmin, ymin, xmax, ymax with min < max.")
        geometry = ogr.CreateGeometryFromWkt(
            f"POLYGON(({xmin} {ymin},{xmax} {ymin},{xmax} {ymax},{xmin} {ymax},{xmin} {ymin}))")
    if geometry is None or geometry.GetDimension() != 2:
        raise ShadingError(f"The region {str(region)[:60]!r} is not a polygon or a bounding box.")
    return geometry


def warp(ds, bounds, cell, srs_wkt, resample):
    out = gdal.Warp("", ds, format="MEM", outputBounds=bounds, xRes=cell, yRes=cell, dstSRS=srs_wkt,
                    resampleAlg=resample, outputType=gdal.GDT_Float32, dstNodata=NODATA)   # as the yardstick
    a = out.ReadAsArray().astype(np.float64)
    return np.where(a == NODATA, np.nan, a), out.GetGeoTransform()


def mask_of(geometry, geotransform, shape, srs_wkt):
    target = gdal.GetDriverByName("MEM").Create("", shape[1], shape[0], 1, gdal.GDT_Byte)
    target.SetGeoTransform(geotransform)
    source = ogr.GetDriverByName("Memory").CreateDataSource("")   # kept referenced: the layer dies with it
    layer = source.CreateLayer("region", osr.SpatialReference(wkt=srs_wkt))
    feature = ogr.Feature(layer.GetLayerDefn())
    feature.SetGeometry(geometry)
    layer.CreateFeature(feature)
    gdal.RasterizeLayer(target, [1], layer, burn_values=[1])
    return target.ReadAsArray().astype(bool)


def prepare(dem_path, relief_path, cell_size, train, validation=None, input_size=256):
    """The pair on a `cell_size` grid in the DEM's CRS, with masks "train" and (if given) "validation".

    Both regions (bbox or WKT) must lie within the overlap of DEM and relief (to one DEM cell);
    the train region must be at least one input tile across and the validation region at least
    32 cells, or the data cannot support the cell size.
    """
    regions = {"train": train, "validation": validation} if validation is not None else {"train": train}
    min_cells = {"train": input_size, "validation": 32}
    dem_ds, relief_ds = open_single_band(dem_path, "DEM"), open_single_band(relief_path, "relief")
    relief_type = relief_ds.GetRasterBand(1).DataType
    if relief_type not in (gdal.GDT_Byte, gdal.GDT_Float32, gdal.GDT_Float64):
        raise ShadingError(f"The relief {relief_path} is {gdal.GetDataTypeName(relief_type)}; it must be "
                           "8-bit (0-255) or float (0-1).")
    srs = osr.SpatialReference(wkt=dem_ds.GetProjection())
    dem_box, relief_box = bounds_in(dem_ds, srs), bounds_in(relief_ds, srs)
    overlap = (max(dem_box[0], relief_box[0]), max(dem_box[1], relief_box[1]),
               min(dem_box[2], relief_box[2]), min(dem_box[3], relief_box[3]))
    if overlap[0] >= overlap[2] or overlap[1] >= overlap[3]:
        raise ShadingError(f"The DEM ({dem_path}) and the relief ({relief_path}) do not overlap.")
    if cell_size <= 0:
        raise ShadingError(f"The cell size must be positive, not {cell_size}.")
    tolerance = abs(dem_ds.GetGeoTransform()[1])
    geometries = {name: region_geometry(r) for name, r in regions.items()}
    for name, g in geometries.items():
        xmin, xmax, ymin, ymax = g.GetEnvelope()
        if (xmin < overlap[0] - tolerance or ymin < overlap[1] - tolerance
                or xmax > overlap[2] + tolerance or ymax > overlap[3] + tolerance):
            raise ShadingError(f"The {name} region {(xmin, ymin, xmax, ymax)} lies outside the data: DEM and "
                               f"relief overlap on {tuple(round(v, 3) for v in overlap)} (DEM CRS).")
        cells = min(xmax - xmin, ymax - ymin) / cell_size
        if cells < min_cells[name]:
            raise ShadingError(f"The {name} region is {cells:.0f} cells across at {cell_size} m; it must be at "
                               f"least {min_cells[name]} cells. Choose a smaller cell size or a larger region.")
    envelopes = np.array([g.GetEnvelope() for g in geometries.values()])
    bounds = (np.floor(envelopes[:, 0].min() / cell_size) * cell_size,
              np.floor(envelopes[:, 2].min() / cell_size) * cell_size,
              np.ceil(envelopes[:, 1].max() / cell_size) * cell_size,
              np.ceil(envelopes[:, 3].max() / cell_size) * cell_size)
    dem, geotransform = warp(dem_ds, bounds, cell_size, srs.ExportToWkt(), "cubic")
    relief, _ = warp(relief_ds, bounds, cell_size, srs.ExportToWkt(), "average")
    if relief_type == gdal.GDT_Byte:
        relief /= 255.0
    masks = {name: mask_of(g, geotransform, dem.shape, srs.ExportToWkt()) for name, g in geometries.items()}
    z_min, z_max = dem_ds.GetRasterBand(1).ComputeRasterMinMax(False)
    return Pair(dem, relief, masks, geotransform, srs.ExportToWkt(), crs_name(srs.ExportToWkt()),
                (float(z_min), float(z_max)))


def crs_name(srs_wkt):
    srs = osr.SpatialReference(wkt=srs_wkt)
    srs.AutoIdentifyEPSG()
    code = srs.GetAuthorityCode(None)
    return f"EPSG:{code}" if code else srs.GetName()


def softened_copy(path, metres, out):
    """The DEM at `path` area-averaged to `metres` cells and resampled cubic back to its own cells, written
    to `out` (a GeoTIFF, or a /vsimem/ path): the fixed softening of the quality figures (`gdalwarp -r
    average` to a coarser cell, then `-r cubic` back; training/degrade.py has the random one)."""
    source = gdal.Open(path)
    _, cell, _, _, _, height = source.GetGeoTransform()
    coarse = gdal.Warp("", source, format="MEM", xRes=metres, yRes=metres, resampleAlg="average")
    gdal.Warp(out, coarse, xRes=cell, yRes=abs(height), resampleAlg="cubic",
              outputBounds=bounds(source), creationOptions=["COMPRESS=DEFLATE", "TILED=YES"])
    return out


def bounds(dataset):
    x0, dx, _, y0, _, dy = dataset.GetGeoTransform()
    return x0, y0 + dy * dataset.RasterYSize, x0 + dx * dataset.RasterXSize, y0


def mem_raster(array, geotransform, srs_wkt, nodata=None):
    ds = gdal.GetDriverByName("MEM").Create("", array.shape[1], array.shape[0], 1, gdal.GDT_Float32)
    ds.SetGeoTransform(geotransform)
    ds.SetProjection(srs_wkt)
    if nodata is not None:
        ds.GetRasterBand(1).SetNoDataValue(nodata)
    ds.GetRasterBand(1).WriteArray(array)
    return ds


def write_geotiff(path, array, geotransform, srs_wkt):
    gdal.GetDriverByName("GTiff").CreateCopy(path, mem_raster(array, geotransform, srs_wkt), options=["COMPRESS=DEFLATE"])


BASELINES = {"gdaldem": {}, "gdaldem-multidir": {"multiDirectional": True}, "gdaldem-igor": {"igor": True}}


def gdaldem_hillshades(pair):
    """gdaldem's 8-bit hillshades of a pair's validation strip, by BASELINES name: the figures' yardsticks."""
    rows, cols, geotransform = strip_window(pair)
    source = mem_raster(np.nan_to_num(pair.dem[rows, cols], nan=NODATA), geotransform, pair.srs_wkt, NODATA)
    return {name: gdal.DEMProcessing("", source, "hillshade", format="MEM", computeEdges=True, **options).ReadAsArray()
            for name, options in BASELINES.items()}
