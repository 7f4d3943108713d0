"""The one output file: a Cloud-Optimized GeoTIFF, from the shading of one process or from the blocks
that the workers of a cluster shaded, and moved to OUTPUT only when complete."""
import os
import signal
from xml.sax.saxutils import escape

from osgeo import gdal

from relief_shading_plugin.core.raster_io import check_free_space

# DEFLATE with the horizontal predictor at every level, at level 1: four times as fast as the default
# level 6, files 4 % larger (measured on a 5000 x 5000 shading), as this one step does not spread over a
# cluster's workers; overviews averaged (nodata 0 stays out of them)
COG_OPTIONS = ["COMPRESS=DEFLATE", "LEVEL=1", "PREDICTOR=YES", "OVERVIEW_COMPRESS=DEFLATE", "OVERVIEW_PREDICTOR=YES",
               "OVERVIEW_RESAMPLING=AVERAGE", "BIGTIFF=IF_SAFER", "NUM_THREADS=ALL_CPUS"]
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
SOURCE = ('<SimpleSource><SourceFilename relativeToVRT="0">{path}</SourceFilename><SourceBand>1</SourceBand>'
          '<SrcRect xOff="0" yOff="0" xSize="{width}" ySize="{height}"/>'
          '<DstRect xOff="{col}" yOff="{row}" xSize="{width}" ySize="{height}"/></SimpleSource>')


def mosaic(plan, blocks, path):
    """A VRT at `path` of the plan's area from its shaded blocks, [(block, GeoTIFF)] (Windows of the
    grid), each at its cells (whole cell offsets, never worked out again from coordinates); the band as
    the blocks have it."""
    first = gdal.Open(blocks[0][1])
    template = first.GetRasterBand(1)
    grid = plan.area_grid(plan.area)
    vrt = gdal.GetDriverByName("VRT").Create(path, grid.width, grid.height, 0)
    vrt.SetGeoTransform(grid.geotransform)
    if plan.projection:
        vrt.SetProjection(plan.projection)
    vrt.SetMetadata(plan.metadata)
    vrt.AddBand(template.DataType)
    band = vrt.GetRasterBand(1)
    band.SetNoDataValue(template.GetNoDataValue())
    band.SetColorInterpretation(template.GetColorInterpretation())
    band.SetDescription(template.GetDescription())
    for index, (block, file) in enumerate(blocks):
        band.SetMetadataItem(f"source_{index}", SOURCE.format(path=escape(file), width=block.width,
                                                              height=block.height, col=block.col - plan.area.col,
                                                              row=block.row - plan.area.row), "new_vrt_sources")
    vrt.FlushCache()
    return path


def write_cog(source, output, partial, progress):
    """Translate the raster at `source` into a COG at `partial`, then move it to `output` (the same
    folder, so the move is atomic). progress(fraction) follows GDAL's work. Ctrl-C (or SIGTERM) stops
    GDAL through its progress callback, which cannot raise, and then raises KeyboardInterrupt."""
    raster = gdal.Open(source)
    # one byte a cell, a third more for the overviews (DEFLATE makes it smaller, but not always much)
    check_free_space(os.path.dirname(partial), raster.RasterXSize * raster.RasterYSize * 4 // 3,
                     "the Cloud-Optimized GeoTIFF")
    raster = None
    stop = []
    handlers = {number: signal.signal(number, lambda *_: stop.append(True)) for number in STOP_SIGNALS}
    try:
        gdal.Translate(partial, source, format="COG", creationOptions=COG_OPTIONS,
                       callback=lambda fraction, *_: 0 if stop else progress(fraction) or 1)
    except RuntimeError:
        if not stop:
            raise
    finally:
        for number, handler in handlers.items():
            signal.signal(number, handler)
    if stop:
        raise KeyboardInterrupt
    os.replace(partial, output)
