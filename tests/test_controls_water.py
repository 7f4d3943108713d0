"""WATER in the core, on real DEMs with the shipped network: the Interlaken lakes and the Kattegat sea
from polygons of the DEMs' own flats (scripts/water_polygons.py), against the README's figures."""
import os

import numpy as np
import pytest
from osgeo import gdal, ogr, osr
from scipy import ndimage

from rasters import INTERLAKEN, dem, read
from recorder import Recorder, water_levels
from relief_shading_plugin.core import Cancelled, ShadeOptions, ShadingError, shade_dem
from relief_shading_plugin.core.model import load_model
from scripts.water_polygons import KATTEGAT_SEA, water_polygons
from shading import BLACK, NETWORK, WHITE, shade_dem_and_read

gdal.UseExceptions()
ogr.UseExceptions()
osr.UseExceptions()

BORDER = load_model(NETWORK).info.tiles.border
INTERLAKEN_WATER = 198   # the README: "the water's tone has std 0 (one grey level, 198)"


@pytest.mark.parametrize("case", ["lakes", "sea"])
def test_water_is_one_even_tone_and_far_shading_is_unchanged(lakes, tmp_path, case):
    if case == "lakes":
        source, polygons = INTERLAKEN, lakes
    else:
        source = dem("kattegat_coast_lowland_3arcsec")
        polygons = water_polygons(source, str(tmp_path / "sea.gpkg"), **KATTEGAT_SEA)
    log = Recorder()
    plain = shade_dem_and_read(source, NETWORK, tmp_path, "plain").levels
    water = shade_dem_and_read(source, NETWORK, tmp_path, "water", log, water=polygons).levels
    nodata = shade_dem_and_read(source, NETWORK, tmp_path, "nodata", water=polygons, water_nodata=True).levels
    inside = nodata == 0
    assert inside.sum() > 10000 and np.std(water[inside]) <= 1.0
    far = ndimage.distance_transform_edt(~inside) > BORDER
    difference = np.abs(plain - water)[far]
    assert difference.max() <= 1 and (difference == 0).mean() > 0.97, "only rounding differs beyond a tile border"
    assert any(message.startswith("Water: ") and "shore level" in message for message in log.infos)


def lake_outline(lakes, tmp_path, index, grow_m=0.0):
    """One lake of `lakes` (by size, largest first), its outline drawn `grow_m` metres too large."""
    source = ogr.Open(lakes)
    layer = source.GetLayer(0)
    shapes = sorted((feature.GetGeometryRef().Clone() for feature in layer), key=lambda shape: -shape.GetArea())
    path = str(tmp_path / f"lake{index}_{grow_m:g}.gpkg")
    out = ogr.GetDriverByName("GPKG").CreateDataSource(path)
    written = out.CreateLayer("water", layer.GetSpatialRef(), ogr.wkbMultiPolygon)
    feature = ogr.Feature(written.GetLayerDefn())
    feature.SetGeometry(ogr.ForceToMultiPolygon(shapes[index].Buffer(grow_m) if grow_m else shapes[index]))
    written.CreateFeature(feature)
    out = None
    return path


def test_water_takes_flat_lands_grey_at_its_level(lakes, tmp_path):
    """The README: water is one even tone, flat land's grey at its level: 198 on the Interlaken lakes, within
    2 grey levels of what the network gives the lakes' own nearly flat surface in the DEM without WATER
    (196); through BRIGHTNESS's curve like every tone."""
    lake = shade_dem_and_read(INTERLAKEN, NETWORK, tmp_path, "lakes_nodata", water=lakes, water_nodata=True).levels == 0
    plain = shade_dem_and_read(INTERLAKEN, NETWORK, tmp_path, "plain").levels
    water = shade_dem_and_read(INTERLAKEN, NETWORK, tmp_path, "water", water=lakes).levels
    assert np.all(water[lake] == INTERLAKEN_WATER) and abs(np.median(plain[lake]) - INTERLAKEN_WATER) <= 2
    light = shade_dem_and_read(INTERLAKEN, NETWORK, tmp_path, "light", water=lakes, brightness=0.4).levels
    curve = BLACK + (WHITE - BLACK) * ((INTERLAKEN_WATER - BLACK) / (WHITE - BLACK)) ** (2.0 ** -0.4)
    assert np.all(light[lake] == round(curve))


def test_a_lakes_level_is_the_10th_percentile_of_its_shore(lakes, tmp_path):
    """The README: a body's level is the 10th percentile of the DEM along its shore, the land cells next
    to it (4 neighbours)."""
    z = read(INTERLAKEN)[0].astype(float)
    for index in range(2):
        log, path = Recorder(), lake_outline(lakes, tmp_path, index)
        shade_dem(INTERLAKEN, str(tmp_path / "nodata.tif"), NETWORK, ShadeOptions(water=path, water_nodata=True),
                  log)
        lake = read(tmp_path / "nodata.tif")[0] == 0
        shore = ndimage.binary_dilation(lake, ndimage.generate_binary_structure(2, 1)) & ~lake
        assert water_levels(log) == [pytest.approx(np.percentile(z[shore], 10), abs=0.006)]


def test_a_lake_drawn_3_cells_too_large_still_gets_the_lakes_level(lakes, tmp_path):
    """The README's reason for a low percentile of the shore: the largest lake (its surface at 556.5 m in the
    DEM), drawn 75 m (3 cells) too large, its shore running up the slopes to 600 m and more, still gets
    a level within 5 m of the lake's."""
    z = read(INTERLAKEN)[0].astype(float)
    nodata = str(tmp_path / "nodata.tif")
    shade_dem(INTERLAKEN, nodata, NETWORK, ShadeOptions(water=lake_outline(lakes, tmp_path, 0), water_nodata=True))
    surface = np.median(z[read(nodata)[0] == 0])
    log = Recorder()
    shade_dem(INTERLAKEN, str(tmp_path / "out.tif"), NETWORK,
              ShadeOptions(water=lake_outline(lakes, tmp_path, 0, grow_m=75.0)), log)
    assert abs(water_levels(log)[0] - surface) < 5.0, (water_levels(log), surface)


def test_water_in_another_crs_lies_where_it_should(lakes, tmp_path):
    """The lakes of a Swiss DEM (EPSG:2056) given in longitude and latitude burn the same cells."""
    geographic = str(tmp_path / "lakes_wgs84.gpkg")
    gdal.VectorTranslate(geographic, lakes, dstSRS="EPSG:4326", format="GPKG")
    assert osr.SpatialReference(ogr.Open(geographic).GetLayer(0).GetSpatialRef().ExportToWkt()).GetAuthorityCode(
        None) == "4326"
    here = shade_dem_and_read(INTERLAKEN, NETWORK, tmp_path, "lakes_nodata", water=lakes, water_nodata=True).levels == 0
    path = str(tmp_path / "there.tif")
    shade_dem(INTERLAKEN, path, NETWORK, ShadeOptions(water=geographic, water_nodata=True))
    there = read(path)[0] == 0
    assert here.sum() > 10000 and np.array_equal(here, there)


def test_water_that_is_not_polygons_or_misses_the_dem_is_said(lakes, tmp_path):
    lines = str(tmp_path / "lines.gpkg")
    gdal.VectorTranslate(lines, lakes, format="GPKG", geometryType="MULTILINESTRING")
    with pytest.raises(ShadingError, match="not polygons"):
        shade_dem(INTERLAKEN, str(tmp_path / "out.tif"), NETWORK, ShadeOptions(water=lines))
    assert not (tmp_path / "out.tif").exists()
    with pytest.raises(ShadingError, match="cannot be read as vector data"):
        shade_dem(INTERLAKEN, str(tmp_path / "out.tif"), NETWORK, ShadeOptions(water=str(tmp_path / "none.gpkg")))
    far = str(tmp_path / "far.gpkg")
    gdal.VectorTranslate(far, lakes, format="GPKG", dstSRS="EPSG:2056",
                         SQLStatement="SELECT ST_Translate(geom, 100000, 0, 0) AS geom FROM water",
                         SQLDialect="SQLITE")
    log = Recorder()
    assert np.array_equal(shade_dem_and_read(INTERLAKEN, NETWORK, tmp_path, "far", log, water=far).levels,
                          shade_dem_and_read(INTERLAKEN, NETWORK, tmp_path, "plain").levels)
    assert any("No polygon of WATER" in message for message in log.warnings)


def test_a_sea_of_nodata_inside_water_polygons_comes_out_as_water(tmp_path):
    """Where the DEM has no data at sea (as many coastal DEMs), WATER still gives the sea its tone."""
    source = dem("kattegat_coast_lowland_3arcsec")
    sea = water_polygons(source, str(tmp_path / "sea.gpkg"), **KATTEGAT_SEA)
    z, dataset = read(source)
    holes = str(tmp_path / "holes.tif")
    gdal.Translate(holes, dataset, noData=-32768)
    copy = gdal.Open(holes, gdal.GA_Update)
    copy.GetRasterBand(1).WriteArray(np.where(z <= 0, -32768, z))
    copy = None
    plain = shade_dem_and_read(holes, NETWORK, tmp_path, "plain").levels
    water = shade_dem_and_read(holes, NETWORK, tmp_path, "water", water=sea).levels
    inside = shade_dem_and_read(source, NETWORK, tmp_path, "nodata", water=sea, water_nodata=True).levels == 0
    assert (plain[inside] == 0).mean() > 0.9, "the sea is nodata without WATER"
    assert np.all(water[inside] > 0) and np.std(water[inside]) <= 1.0


def test_the_water_scan_of_a_whole_dem_can_be_cancelled(lakes, tmp_path):
    class Stop(Recorder):
        def cancelled(self):
            return True

    log = Stop()
    with pytest.raises(Cancelled):
        shade_dem(INTERLAKEN, str(tmp_path / "out.tif"), NETWORK, ShadeOptions(water=lakes), log)
    assert not any(message.startswith(("Water: ", "Shading ")) for message in log.infos), "stopped while planning"
    assert os.listdir(tmp_path) == []


def box(x_min, x_max, y_min, y_max):
    ring = ogr.Geometry(ogr.wkbLinearRing)
    for x, y in ((x_min, y_min), (x_max, y_min), (x_max, y_max), (x_min, y_max), (x_min, y_min)):
        ring.AddPoint_2D(x, y)
    polygon = ogr.Geometry(ogr.wkbPolygon)
    polygon.AddGeometry(ring)
    return polygon


def test_a_lake_drawn_in_two_pieces_is_one_body(lakes, tmp_path):
    """Lake Thun cut in two features along a line: one level, so the same shading as the whole lake."""
    source = ogr.Open(lakes)
    layer = source.GetLayer(0)
    shapes = [feature.GetGeometryRef().Clone() for feature in layer]
    lake = max(shapes, key=lambda shape: shape.GetArea())
    x_min, x_max, y_min, y_max = lake.GetEnvelope()
    middle = (x_min + x_max) / 2
    halves = [lake.Intersection(box(x_min - 1, middle, y_min - 1, y_max + 1)),
              lake.Intersection(box(middle, x_max + 1, y_min - 1, y_max + 1))]
    assert all(half.GetArea() > 0.2 * lake.GetArea() for half in halves)
    pieces = str(tmp_path / "pieces.gpkg")
    out = ogr.GetDriverByName("GPKG").CreateDataSource(pieces)
    written = out.CreateLayer("water", layer.GetSpatialRef(), ogr.wkbMultiPolygon)
    for shape in [s for s in shapes if s is not lake] + halves:
        feature = ogr.Feature(written.GetLayerDefn())
        feature.SetGeometry(ogr.ForceToMultiPolygon(shape))
        written.CreateFeature(feature)
    out = None
    log = Recorder()
    split = shade_dem_and_read(INTERLAKEN, NETWORK, tmp_path, "split", log, water=pieces).levels
    assert np.array_equal(split, shade_dem_and_read(INTERLAKEN, NETWORK, tmp_path, "whole", water=lakes).levels)
    assert any(message.startswith(f"Water: {len(shapes)} bodies") for message in log.infos)


def test_water_leaves_gdal_without_a_warning(lakes, tmp_path):
    """GDAL 3.11 deprecates the vector driver "Memory", which the water's layer on the grid used."""
    warnings = []
    gdal.PushErrorHandler(lambda level, number, message: warnings.append(message) if level == gdal.CE_Warning else None)
    try:
        shade_dem_and_read(INTERLAKEN, NETWORK, tmp_path, "water", water=lakes)
    finally:
        gdal.PopErrorHandler()
    assert warnings == []
