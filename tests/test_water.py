"""WATER on a small DEM with tiny exact models (tests/onnx_graphs.py), against the README: each body's level
is the 10th percentile of the DEM along its shore (the land cells next to it), cells inside read as that
level before shading and come out as flat land's grey at that level. Fast enough for make mutants."""
import os

import numpy as np
import pytest
from osgeo import gdal, ogr

from lake_valley import LAKE, box, polygons, valley
from rasters import read, write_dem
from recorder import Recorder, water_levels
from relief_shading_plugin.core import ShadeOptions, ShadingError, shade_dem
from shading import shade_dem_and_read

gdal.UseExceptions()
ogr.UseExceptions()

def shore(mask):
    """Cells outside `mask` with a 4-neighbour inside it."""
    grown = mask.copy()
    grown[1:] |= mask[:-1]
    grown[:-1] |= mask[1:]
    grown[:, 1:] |= mask[:, :-1]
    grown[:, :-1] |= mask[:, 1:]
    return grown & ~mask


def test_the_level_is_the_10th_percentile_of_the_shore_and_water_its_flat_grey(models, tmp_path):
    """The identity model shades each cell with its normalised elevation: so water's grey tells its level."""
    source, z = valley(tmp_path)
    lake = np.zeros(z.shape, bool)
    lake[LAKE] = True
    level = np.percentile(z[shore(lake)], 10)
    log = Recorder()
    shading = shade_dem_and_read(source, models["identity"], tmp_path, report=log,
                                 water=polygons(tmp_path, [box(40, 80, 40, 80)])).levels
    assert water_levels(log) == [pytest.approx(level, abs=0.006)]
    grey = 1 + 254 * (level - z.min()) / (z.max() - z.min())
    plain = shade_dem_and_read(source, models["identity"], tmp_path, "plain").levels
    assert np.all(np.abs(shading[lake] - grey) <= 0.5) and np.array_equal(shading[~lake], plain[~lake])


def test_cells_inside_read_as_the_level_before_shading(models, tmp_path):
    """Lambert shading of the shore sees the lake flat at its level: as a DEM whose lake is that flat."""
    source, z = valley(tmp_path)
    log = Recorder()
    same_range = {"z_min": float(z.min()), "z_max": float(z.max())}   # the lake bed is gone from the flat DEM
    water = shade_dem_and_read(source, models["lambert"], tmp_path, "water", log,
                               water=polygons(tmp_path, [box(40, 80, 40, 80)]), water_nodata=True, **same_range).levels
    flat = z.copy()
    flat[LAKE] = water_levels(log)[0]
    by_hand = shade_dem_and_read(write_dem(tmp_path / "flat_dem.tif", flat), models["lambert"], tmp_path, "flat",
                                 **same_range).levels
    lake = np.zeros(z.shape, bool)
    lake[LAKE] = True
    assert np.all(water[lake] == 0) and np.abs(water - by_hand)[~lake].max() <= 1


def test_pieces_that_touch_are_one_body_and_apart_are_two(models, tmp_path):
    source, _ = valley(tmp_path)
    whole, log = polygons(tmp_path, [box(40, 80, 40, 80)], name="whole"), Recorder()
    pieces = polygons(tmp_path, [box(40, 80, 40, 60), box(40, 80, 60, 80)], name="pieces")
    assert np.array_equal(shade_dem_and_read(source, models["identity"], tmp_path, "pieces", log, water=pieces).levels,
                          shade_dem_and_read(source, models["identity"], tmp_path, "whole", water=whole).levels)
    assert len(water_levels(log)) == 1
    apart, log = polygons(tmp_path, [box(40, 80, 40, 80), box(5, 15, 5, 15)], name="apart"), Recorder()
    shade_dem_and_read(source, models["identity"], tmp_path, "apart", log, water=apart)
    assert len(water_levels(log)) == 2 and water_levels(log)[0] != water_levels(log)[1]


def test_a_multipolygon_in_another_crs_burns_the_same_cells(models, tmp_path):
    source, _ = valley(tmp_path)
    here = polygons(tmp_path, [box(40, 80, 40, 60), box(40, 80, 65, 80)], name="here")
    geographic = str(tmp_path / "geographic.gpkg")
    gdal.VectorTranslate(geographic, here, dstSRS="EPSG:4326", format="GPKG", geometryType="MULTIPOLYGON",
                         SQLStatement="SELECT ST_Collect(geom) AS geom FROM here", SQLDialect="SQLITE")
    cells = [shade_dem_and_read(source, models["identity"], tmp_path, name, water=path, water_nodata=True).levels == 0
             for name, path in (("here", here), ("there", geographic))]
    assert cells[0].sum() == 40 * 35 and np.array_equal(*cells)


def test_water_over_the_whole_dem_takes_the_percentile_of_its_own_cells(models, tmp_path, monkeypatch):
    """Of the cells that hold data; and the run leaves nothing in the folder it runs in."""
    source, z = valley(tmp_path, holes=(slice(0, 30), slice(0, 120)))
    log = Recorder()
    (tmp_path / "out").mkdir()
    monkeypatch.chdir(tmp_path / "out")
    shade_dem_and_read(source, models["identity"], tmp_path, report=log,
                       water=polygons(tmp_path, [box(-5, 125, -5, 125)]))
    assert water_levels(log) == [pytest.approx(np.percentile(z[z != -9999], 10), abs=0.006)]
    assert os.listdir(tmp_path / "out") == []


def test_shore_cells_without_data_do_not_count_and_holes_under_water_are_water(models, tmp_path):
    rows = (slice(30, 90), slice(30, 40))   # nodata along the west shore (and on into the lake)
    source, z = valley(tmp_path, holes=rows)
    lake = np.zeros(z.shape, bool)
    lake[LAKE] = True
    valid = z != -9999
    log = Recorder()
    shading = shade_dem_and_read(source, models["identity"], tmp_path, report=log,
                                 water=polygons(tmp_path, [box(40, 80, 38, 80)])).levels
    lake[40:80, 38:40] = True
    assert water_levels(log) == [pytest.approx(np.percentile(z[shore(lake) & valid], 10), abs=0.006)]
    assert np.all(shading[lake] > 0) and np.all(shading[~lake & ~valid] == 0)


def test_polygons_off_the_dem_are_said_and_change_nothing(models, tmp_path):
    source, _ = valley(tmp_path)
    log = Recorder()
    far = shade_dem_and_read(source, models["identity"], tmp_path, "far", log,
                             water=polygons(tmp_path, [box(500, 600, 500, 600)])).levels
    assert np.array_equal(far, shade_dem_and_read(source, models["identity"], tmp_path, "plain").levels)
    assert any("No polygon of WATER" in message for message in log.warnings)


def test_water_that_is_not_polygons_or_not_there_is_refused(models, tmp_path):
    source, _ = valley(tmp_path)
    line = ogr.Geometry(ogr.wkbLineString)
    line.AddPoint_2D(0, 0)
    line.AddPoint_2D(900, -900)
    for water, layer, message in [(polygons(tmp_path, [line], name="lines", geometry=ogr.wkbLineString), None,
                                   "holds Line String geometries, not polygons"),
                                  (str(tmp_path / "none.gpkg"), None, "cannot be read as vector data"),
                                  (polygons(tmp_path, [box(40, 80, 40, 80)]), "lakes",
                                   "has no layer 'lakes'; its layers are water")]:
        with pytest.raises(ShadingError, match=message):
            shade_dem(source, str(tmp_path / "out.tif"), models["identity"],
                      ShadeOptions(water=water, water_layer=layer))
        assert not (tmp_path / "out.tif").exists()


def test_each_body_gets_the_percentile_of_its_own_shore(models, tmp_path):
    source, z = valley(tmp_path)
    log = Recorder()
    shade_dem_and_read(source, models["identity"], tmp_path, report=log,
                       water=polygons(tmp_path, [box(40, 80, 40, 80), box(5, 15, 5, 15)]))
    levels = []
    for rows, cols in ((slice(5, 15), slice(5, 15)), LAKE):   # bodies in the order of their first cell
        body = np.zeros(z.shape, bool)
        body[rows, cols] = True
        levels.append(np.percentile(z[shore(body)], 10))
    assert sorted(water_levels(log)) == pytest.approx(sorted(levels), abs=0.006)


def test_a_lake_across_the_scans_chunks_of_rows_and_in_small_windows(models, tmp_path):
    """The shore scan reads 512 rows at a time: a lake across rows 480 - 540 gets the level of its whole
    shore, and windows of 37 cells shade it as one window does."""
    rows, cols = np.mgrid[0:700, 0:60]
    z = 200 + 0.5 * np.abs(cols - 30) + 0.2 * np.abs(rows - 510) + 3 * np.sin(rows / 7) * np.cos(cols / 5)
    z[480:540, 20:45] = 150
    source = write_dem(tmp_path / "tall.tif", z)
    lake = np.zeros(z.shape, bool)
    lake[480:540, 20:45] = True
    log = Recorder()
    water = polygons(tmp_path, [box(480, 540, 20, 45)])
    whole = shade_dem_and_read(source, models["identity"], tmp_path, "whole", log, water=water).levels
    assert water_levels(log) == [pytest.approx(np.percentile(z[shore(lake)], 10), abs=0.006)]
    windows = shade_dem_and_read(source, models["identity"], tmp_path, "windows", water=water, window=37).levels
    assert np.array_equal(windows, whole)


def test_features_without_geometry_are_skipped_and_invalid_polygons_mended(models, tmp_path):
    """An empty feature before the lake changes nothing; a bow tie (its outline crossing itself) is
    mended into its two triangles, as GDAL's MakeValid does."""
    source, _ = valley(tmp_path)
    lake = polygons(tmp_path, [box(40, 80, 40, 80)], name="lake")
    empty = ogr.Geometry(ogr.wkbPolygon)
    with_empty = polygons(tmp_path, [None, empty, box(40, 80, 40, 80)], name="with_empty")
    assert np.array_equal(
        shade_dem_and_read(source, models["identity"], tmp_path, "with_empty", water=with_empty).levels,
        shade_dem_and_read(source, models["identity"], tmp_path, "lake", water=lake).levels)
    bow_tie = ogr.CreateGeometryFromWkt("POLYGON ((1200 -1200, 2400 -2400, 2400 -1200, 1200 -2400, 1200 -1200))")
    assert not bow_tie.IsValid()
    mended = shade_dem_and_read(source, models["identity"], tmp_path, "mended",
                                water=polygons(tmp_path, [bow_tie], name="bow"), water_nodata=True).levels == 0
    assert mended[60, 45] and mended[60, 75] and not mended[45, 60] and not mended[75, 60]   # west and east


def test_a_curved_outline_and_a_dem_without_crs(models, tmp_path):
    """A lake drawn with arcs (a CURVEPOLYGON) burns as its straight-edged approximation; on a DEM without
    a CRS the polygons are taken to be in the DEM's coordinates."""
    source, z = valley(tmp_path)
    circle = ogr.CreateGeometryFromWkt("CURVEPOLYGON (CIRCULARSTRING (1200 -1800, 2400 -1800, 1200 -1800))")
    burnt = shade_dem_and_read(source, models["identity"], tmp_path, "circle",
                               water=polygons(tmp_path, [circle], name="circle", geometry=ogr.wkbCurvePolygon),
                               water_nodata=True).levels == 0
    rows, cols = np.mgrid[0:120, 0:120]
    inside = np.hypot(rows + 0.5 - 60, cols + 0.5 - 60) < 19.5
    assert np.all(burnt[inside]) and burnt.sum() < np.pi * 20.5 ** 2
    bare = write_dem(tmp_path / "bare_dem.tif", z, epsg=None)
    cells = shade_dem_and_read(bare, models["identity"], tmp_path, "bare",
                               water=polygons(tmp_path, [box(40, 80, 40, 80)]), water_nodata=True).levels == 0
    assert cells.sum() == 1600 and np.all(cells[LAKE])


def test_water_given_as_a_raster_or_by_a_layer_name(models, tmp_path):
    source, _ = valley(tmp_path)
    with pytest.raises(ShadingError, match=r"WATER \S+ cannot be read as vector data( \(.+\))?\. Choose polygons of "
                                           r"lakes or sea in a format GDAL reads, such as GeoPackage or Shapefile\.$"):
        shade_dem(source, str(tmp_path / "out.tif"), models["identity"], ShadeOptions(water=source))
    with pytest.raises(ShadingError, match=r"cannot be read as vector data \(.+\)\. Choose"):
        shade_dem(source, str(tmp_path / "out.tif"), models["identity"],
                  ShadeOptions(water=str(tmp_path / "none.gpkg")))
    named = shade_dem_and_read(source, models["identity"], tmp_path, "named",
                               water=polygons(tmp_path, [box(40, 80, 40, 80)]), water_layer="water",
                               water_nodata=True).levels
    assert (named == 0).sum() == 1600
    two = polygons(tmp_path, [box(40, 80, 40, 80)])
    gdal.VectorTranslate(two, two, accessMode="update", layerName="islands")
    with pytest.raises(ShadingError, match=r"has no layer 'lakes'; its layers are water, islands\.$"):
        shade_dem(source, str(tmp_path / "out.tif"), models["identity"], ShadeOptions(water=two, water_layer="lakes"))


def test_an_empty_layer_is_said_and_changes_nothing(models, tmp_path):
    source, _ = valley(tmp_path)
    log = Recorder()
    empty = shade_dem_and_read(source, models["identity"], tmp_path, "empty", log, water=polygons(tmp_path, [])).levels
    assert np.array_equal(empty, shade_dem_and_read(source, models["identity"], tmp_path, "plain").levels)
    assert any("No polygon of WATER" in message for message in log.warnings)
