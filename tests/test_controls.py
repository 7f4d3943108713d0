"""The cartographer's controls in the core, on real DEMs with the shipped network: tone, water, a
preview extent, cells from the map scale, and where the network runs."""
import math
import os

import numpy as np
import onnxruntime
import pytest
from osgeo import gdal, ogr, osr
from scipy import ndimage

from rasters import ROOT, dem, read
from recorder import Recorder
from relief_shading_plugin.core import Cancelled, ShadeOptions, ShadingError, shade_dem
from relief_shading_plugin.core.model import (CPU_PROVIDER, GPU_PROVIDERS, execution_providers, load_model,
                                              model_for_map_scale, shipped_models)
from relief_shading_plugin.core.scale import cell_size_for_scale
from relief_shading_plugin.core.slope import horn_gradients
from relief_shading_plugin.core.tone import STEEP
from scripts.water_polygons import INTERLAKEN_LAKES, KATTEGAT_SEA, water_polygons

NETWORK = shipped_models()["neural_swisstopo_smr100"]
BORDER = load_model(NETWORK).info.tiles.border
INTERLAKEN = os.path.join(ROOT, "..", "shared", "data", "interlaken", "dem_terraintiles_25m.tif")
TONES = {"aerial_perspective": 0.6, "contrast": 1.5, "brightness": 0.4, "flat_detail": 1.0}


def shaded(tmp_path, source, name="out", report=None, **options):
    path = str(tmp_path / f"{name}.tif")
    shade_dem(source, path, NETWORK, ShadeOptions(**options), report)
    return read(path)[0].astype(int)


@pytest.fixture(scope="module")
def helens():
    return dem("mount_st_helens_volcano_30m")


@pytest.fixture(scope="module")
def helens_default(helens, tmp_path_factory):
    return shaded(tmp_path_factory.mktemp("default"), helens)


@pytest.fixture(scope="module")
def lakes(tmp_path_factory):
    if not os.path.exists(INTERLAKEN):
        pytest.skip("the shared data is not here")
    return water_polygons(INTERLAKEN, str(tmp_path_factory.mktemp("water") / "lakes.gpkg"), **INTERLAKEN_LAKES)


def test_empty_or_neutral_controls_leave_the_shading_as_it_is(helens, helens_default, tmp_path):
    neutral = shaded(tmp_path, helens, aerial_perspective=0, contrast=1, brightness=0, flat_detail=0, device="auto")
    assert np.array_equal(neutral, helens_default)


@pytest.mark.parametrize("azimuth", [None, 200])
@pytest.mark.parametrize("control", [*TONES, "water", "all"])
def test_every_control_is_the_same_in_any_window(helens, lakes, tmp_path, control, azimuth):
    source, options = helens, {"azimuth": azimuth}
    if control in ("water", "all"):
        source, options["water"] = INTERLAKEN, lakes
    if control in TONES:
        options[control] = TONES[control]
    if control == "all":
        options.update(TONES)
    whole = shaded(tmp_path, source, "whole", **options)
    assert np.array_equal(shaded(tmp_path, source, "windows", window=97, **options), whole)
    assert not np.array_equal(shaded(tmp_path, source, "plain", azimuth=azimuth), whole), "the control acts"


def departure(shading, z, quantile):
    """Local contrast (std of shading minus its 9-cell mean) in the cells above the `quantile` of z."""
    detail = shading - ndimage.uniform_filter(shading.astype(float), 9)
    high = z >= np.quantile(z, quantile)
    return detail[high].std() if quantile > 0.5 else detail[z <= np.quantile(z, quantile)].std()


@pytest.mark.parametrize("amount", [0.6, -0.6])
def test_aerial_perspective_crisps_peaks_and_lets_valleys_recede(tmp_path, amount):
    source = dem("san_gabriel_mountains_30m")
    z = read(source)[0].astype(float)
    plain, aerial = shaded(tmp_path, source, "plain"), shaded(tmp_path, source, aerial_perspective=amount)
    peaks = departure(aerial, z, 0.8) / departure(plain, z, 0.8)
    valleys = departure(aerial, z, 0.2) / departure(plain, z, 0.2)
    if amount > 0:
        assert peaks > 1.15 and valleys < 0.85, (peaks, valleys)
    else:
        assert peaks < 0.85 and valleys > 1.15, (peaks, valleys)


def test_contrast_pivots_on_the_tone_of_flat_land(lakes, tmp_path):
    water = shaded(tmp_path, INTERLAKEN, "water", water=lakes)
    strong = shaded(tmp_path, INTERLAKEN, "strong", water=lakes, contrast=2.0)
    lake = read(shaded_nodata(tmp_path, lakes))[0] == 0
    assert np.array_equal(strong[lake], water[lake]), "lakes keep the network's even grey"
    assert np.std(strong[~lake]) > 1.6 * np.std(water[~lake])


def shaded_nodata(tmp_path, lakes):
    path = str(tmp_path / "lakes_nodata.tif")
    shade_dem(INTERLAKEN, path, NETWORK, ShadeOptions(water=lakes, water_nodata=True))
    return path


def test_brightness_keeps_black_and_white_and_lightens_the_rest(helens, helens_default, tmp_path):
    light = shaded(tmp_path, helens, brightness=0.4)
    data = helens_default > 0
    assert light[data].mean() > helens_default[data].mean() + 10
    assert np.all(light[helens_default == 255] == 255) and np.all(light[data] >= helens_default[data])
    assert np.array_equal(light == 0, helens_default == 0), "nodata stays nodata"


def test_flat_detail_brings_out_lowland_landforms_and_leaves_steep_slopes_alone(tmp_path):
    lowland, mountains = dem("dallas_flat_lowland_3arcsec"), dem("san_gabriel_mountains_30m")
    assert np.std(shaded(tmp_path, lowland, flat_detail=1.0)) > 2 * np.std(shaded(tmp_path, lowland, "plain"))
    plain, detail = shaded(tmp_path, mountains, "plain_m"), shaded(tmp_path, mountains, "detail_m", flat_detail=1.0)
    p, q = horn_gradients(np.pad(read(mountains)[0].astype(float), 1, mode="reflect", reflect_type="odd"), 30.0)
    steep = np.degrees(np.arctan(np.hypot(p, q))) >= STEEP
    assert steep.mean() > 0.5 and np.array_equal(detail[steep], plain[steep])
    assert not np.array_equal(detail[~steep], plain[~steep])


@pytest.mark.parametrize("case", ["lakes", "sea"])
def test_water_is_one_even_tone_and_far_shading_is_unchanged(lakes, tmp_path, case):
    if case == "lakes":
        source, polygons = INTERLAKEN, lakes
    else:
        source = dem("kattegat_coast_lowland_3arcsec")
        polygons = water_polygons(source, str(tmp_path / "sea.gpkg"), **KATTEGAT_SEA)
    log = Recorder()
    plain, water = shaded(tmp_path, source, "plain"), shaded(tmp_path, source, "water", log, water=polygons)
    nodata = shaded(tmp_path, source, "nodata", water=polygons, water_nodata=True)
    inside = nodata == 0
    assert inside.sum() > 10000 and np.std(water[inside]) <= 1.0
    far = ndimage.distance_transform_edt(~inside) > BORDER
    difference = np.abs(plain - water)[far]
    assert difference.max() <= 1 and (difference == 0).mean() > 0.97, "only rounding differs beyond a tile border"
    assert any(message.startswith("Water: ") and "shore level" in message for message in log.infos)


def test_water_leaves_gdal_without_a_warning(lakes, tmp_path):
    """GDAL 3.11 deprecates the vector driver "Memory", which the water's layer on the grid used."""
    warnings = []
    gdal.PushErrorHandler(lambda level, number, message: warnings.append(message) if level == gdal.CE_Warning else None)
    try:
        shaded(tmp_path, INTERLAKEN, "water", water=lakes)
    finally:
        gdal.PopErrorHandler()
    assert warnings == []


def test_water_in_another_crs_lies_where_it_should(lakes, tmp_path):
    """The lakes of a Swiss DEM (EPSG:2056) given in longitude and latitude burn the same cells."""
    geographic = str(tmp_path / "lakes_wgs84.gpkg")
    gdal.VectorTranslate(geographic, lakes, dstSRS="EPSG:4326", format="GPKG")
    assert osr.SpatialReference(ogr.Open(geographic).GetLayer(0).GetSpatialRef().ExportToWkt()).GetAuthorityCode(
        None) == "4326"
    here = read(shaded_nodata(tmp_path, lakes))[0] == 0
    path = str(tmp_path / "there.tif")
    shade_dem(INTERLAKEN, path, NETWORK, ShadeOptions(water=geographic, water_nodata=True))
    there = read(path)[0] == 0
    assert (here != there).sum() <= 0.01 * here.sum()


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
    assert np.array_equal(shaded(tmp_path, INTERLAKEN, "far", log, water=far), shaded(tmp_path, INTERLAKEN, "plain"))
    assert any("No polygon of WATER" in message for message in log.warnings)


@pytest.mark.parametrize("azimuth", [None, 200])
def test_a_preview_extent_shades_exactly_those_cells_of_the_whole_run(helens, tmp_path, azimuth):
    """Mount St Helens has holes, so the preview's fill of only its own cells is checked too."""
    whole = shaded(tmp_path, helens, "whole", azimuth=azimuth)
    x0, cell, _, y0, _, _ = gdal.Open(helens).GetGeoTransform()
    extent = (x0 + 50 * cell + 7, y0 - 300 * cell - 3, x0 + 250 * cell - 5, y0 - 100 * cell + 2)
    log = Recorder()
    path = str(tmp_path / "preview.tif")
    shade_dem(helens, path, NETWORK, ShadeOptions(azimuth=azimuth, extent=extent), log)
    preview, dataset = read(path)
    assert dataset.GetGeoTransform() == (x0 + 50 * cell, cell, 0, y0 - 99 * cell, 0, -cell)
    assert preview.shape == (202, 200) and np.array_equal(preview, whole[99:301, 50:250])
    assert any(f"Shading {202 * 200:,} cells (the extent" in message for message in log.infos)


def test_an_extent_off_the_dem_is_refused(helens, tmp_path):
    x0, cell, _, y0, _, _ = gdal.Open(helens).GetGeoTransform()
    with pytest.raises(ShadingError, match="does not meet the DEM"):
        shade_dem(helens, str(tmp_path / "out.tif"), NETWORK, ShadeOptions(extent=(x0 - 900, y0, x0 - 100, y0 + 900)))
    assert not (tmp_path / "out.tif").exists()


def test_the_map_scale_sets_the_cells_and_says_why(helens, tmp_path):
    assert cell_size_for_scale(100000) == 10 and cell_size_for_scale(250000) == 25
    log = Recorder()
    result = shade_dem(helens, str(tmp_path / "coarse.tif"), NETWORK, ShadeOptions(map_scale=500000), log)
    assert math.isclose(result.cell_size_m, 50, rel_tol=0.01)
    assert any("MAP_SCALE 1:500,000 asks for cells of 50 m" in message for message in log.infos)
    log = Recorder()
    result = shade_dem(helens, str(tmp_path / "own.tif"), NETWORK, ShadeOptions(map_scale=100000), log)
    assert result.cell_size_m == 30 and any("shaded on its own cells" in message for message in log.infos)
    result = shade_dem(helens, str(tmp_path / "given.tif"), NETWORK, ShadeOptions(map_scale=500000, cell_size=40))
    assert math.isclose(result.cell_size_m, 40, rel_tol=0.01), "CELL_SIZE wins over MAP_SCALE"


def test_the_map_scale_picks_the_network_of_its_cells():
    models = shipped_models()
    assert model_for_map_scale(models, 250000) == models["neural_swisstopo_smr100_25m"]
    assert model_for_map_scale(models, 100000) == models["neural_swisstopo_smr100"]
    assert model_for_map_scale(models, 50000) == models["neural_swisstopo_smr100"]


def test_device_choice_follows_what_onnxruntime_offers():
    assert set(GPU_PROVIDERS) <= set(onnxruntime.get_all_providers()), "real provider names"
    available = onnxruntime.get_available_providers()
    assert execution_providers(available, "cpu") == [CPU_PROVIDER]
    gpus = [name for name in GPU_PROVIDERS if name in available]
    assert execution_providers(available, "auto") == gpus[:1] + [CPU_PROVIDER]
    assert execution_providers([CPU_PROVIDER, "DmlExecutionProvider"], "gpu") == ["DmlExecutionProvider",
                                                                                  CPU_PROVIDER]
    with pytest.raises(ShadingError, match="onnxruntime-gpu"):
        execution_providers([CPU_PROVIDER], "gpu")
    with pytest.raises(ShadingError, match="DEVICE must be one of"):
        execution_providers(available, "tpu")


def test_the_log_names_the_provider_and_threads_and_a_missing_gpu_is_said(helens, tmp_path):
    log = Recorder()
    shade_dem(helens, str(tmp_path / "cpu.tif"), NETWORK, ShadeOptions(device="cpu"), log)
    assert any(f"on the CPU with {os.cpu_count()} threads (onnxruntime CPUExecutionProvider)" in message
               for message in log.infos)
    if not set(GPU_PROVIDERS) & set(onnxruntime.get_available_providers()):
        with pytest.raises(ShadingError, match="offers no GPU"):
            shade_dem(helens, str(tmp_path / "gpu.tif"), NETWORK, ShadeOptions(device="gpu"))
        assert not (tmp_path / "gpu.tif").exists()


@pytest.mark.parametrize("name, value", [("aerial_perspective", 1.5), ("contrast", 0), ("brightness", -2),
                                         ("flat_detail", 1.2)])
def test_a_control_out_of_range_is_refused_by_name(helens, tmp_path, name, value):
    with pytest.raises(ShadingError, match=name.upper()):
        shade_dem(helens, str(tmp_path / "out.tif"), NETWORK, ShadeOptions(**{name: value}))
    assert not (tmp_path / "out.tif").exists()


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
    plain, water = shaded(tmp_path, holes, "plain"), shaded(tmp_path, holes, "water", water=sea)
    inside = shaded(tmp_path, source, "nodata", water=sea, water_nodata=True) == 0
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
    split = shaded(tmp_path, INTERLAKEN, "split", log, water=pieces)
    assert np.array_equal(split, shaded(tmp_path, INTERLAKEN, "whole", water=lakes))
    assert any(message.startswith(f"Water: {len(shapes)} bodies") for message in log.infos)
