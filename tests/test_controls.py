"""The cartographer's controls in the core, on real DEMs with the shipped network: tone, water, a
preview extent, cells from the map scale, and where the network runs."""
import math
import os
import re

import numpy as np
import onnxruntime
import pytest
from osgeo import gdal, ogr, osr
from scipy import ndimage

from rasters import SHARED, dem, read, write_dem
from recorder import Recorder
from relief_shading_plugin.core import Cancelled, ShadeOptions, ShadingError, shade_dem
from relief_shading_plugin.core.model import (CPU_PROVIDER, GPU_PROVIDERS, execution_providers, load_model,
                                              model_for_map_scale, shipped_models)
from relief_shading_plugin.core.scale import cell_size_for_scale
from relief_shading_plugin.core.slope import horn_gradients
from scripts.water_polygons import INTERLAKEN_LAKES, KATTEGAT_SEA, water_polygons

NETWORK = shipped_models()["neural_swisstopo_smr100"]
BORDER = load_model(NETWORK).info.tiles.border
INTERLAKEN = os.path.join(SHARED, "data", "interlaken", "dem_terraintiles_25m.tif")
TONES = {"aerial_perspective": 0.6, "contrast": 1.5, "brightness": 0.4, "flat_detail": 1.0}
# the README's figures, stated here rather than taken from the code under test
FLAT_GREY = (1 + 254 * 0.77, 1 + 254 * 0.80)   # "the network's grey of flat land ... 0.77 - 0.80", as grey levels
INTERLAKEN_WATER = 197        # "the water's tone has std 0 (one grey level, 197)"
FLAT_DETAIL_STEEP = 10.0      # degrees: "fading smoothly to none at 10°"
BLACK, WHITE = 1, 255         # shading 0 and 1 as grey levels (0 is nodata)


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


@pytest.mark.parametrize("control", [{"contrast": 2.0}, {"aerial_perspective": 1.0}, {"aerial_perspective": -1.0}],
                         ids=["contrast", "aerial", "aerial-reversed"])
def test_contrast_and_aerial_perspective_pivot_on_flat_lands_grey(tmp_path, control):
    """A plain (Dallas) keeps its grey, the network's grey of flat land: at CONTRAST 2 its mean stays at
    198.5 (197.7 without), not white, while its departures from that grey grow."""
    source = dem("dallas_flat_lowland_3arcsec")
    plain, changed = shaded(tmp_path, source, "plain"), shaded(tmp_path, source, **control)
    assert FLAT_GREY[0] - 2 < plain.mean() < FLAT_GREY[1] + 2
    assert abs(changed.mean() - plain.mean()) < 1.5 and (changed == WHITE).mean() < 0.001, changed.mean()
    if "contrast" in control:
        assert np.std(changed) > 1.8 * np.std(plain)
    else:   # the plain's lowest cells flatten or sharpen opposite to its highest
        assert not np.array_equal(changed, plain)


def test_contrast_strengthens_the_relief_of_mountains(lakes, tmp_path):
    water = shaded(tmp_path, INTERLAKEN, "water", water=lakes)
    strong = shaded(tmp_path, INTERLAKEN, "strong", water=lakes, contrast=2.0)
    lake = read(shaded_nodata(tmp_path, lakes))[0] == 0
    assert np.std(strong[~lake]) > 1.6 * np.std(water[~lake])


def shaded_nodata(tmp_path, lakes):
    path = str(tmp_path / "lakes_nodata.tif")
    shade_dem(INTERLAKEN, path, NETWORK, ShadeOptions(water=lakes, water_nodata=True))
    return path


def test_brightness_lightens_the_middle_tones(helens, helens_default, tmp_path):
    light = shaded(tmp_path, helens, brightness=0.4)
    data = helens_default > 0
    assert light[data].mean() > helens_default[data].mean() + 10 and np.all(light[data] >= helens_default[data])
    assert np.array_equal(light == 0, helens_default == 0), "nodata stays nodata"


@pytest.mark.parametrize("brightness", [0.8, -0.8])
def test_brightness_keeps_black_black_and_white_white(models, tmp_path, brightness):
    """On a shading that holds both black and white (the identity model shades each cell with its
    elevation, a ramp from below Z_MIN to above Z_MAX), BRIGHTNESS keeps black and white and raises the
    tones between to the power 2^-b."""
    ramp = write_dem(tmp_path / "ramp.tif", np.tile(np.linspace(-500.0, 1500.0, 300), (200, 1)))
    z = read(ramp)[0].astype(float)
    path = str(tmp_path / "curved.tif")
    shade_dem(ramp, path, models["identity"], ShadeOptions(z_min=0, z_max=1000, brightness=brightness))
    curved = read(path)[0].astype(int)
    black, white = z <= 0, z >= 1000
    assert black.sum() > 10000 and white.sum() > 10000
    assert np.all(curved[black] == BLACK) and np.all(curved[white] == WHITE)
    expected = BLACK + (WHITE - BLACK) * np.clip(z / 1000, 0, 1) ** (2.0 ** -brightness)
    assert np.abs(curved - expected).max() <= 1


def test_flat_detail_brings_out_lowland_landforms_and_leaves_steep_slopes_alone(tmp_path):
    lowland, mountains = dem("dallas_flat_lowland_3arcsec"), dem("san_gabriel_mountains_30m")
    assert np.std(shaded(tmp_path, lowland, flat_detail=1.0)) > 2 * np.std(shaded(tmp_path, lowland, "plain"))
    plain, detail = shaded(tmp_path, mountains, "plain_m"), shaded(tmp_path, mountains, "detail_m", flat_detail=1.0)
    p, q = horn_gradients(np.pad(read(mountains)[0].astype(float), 1, mode="reflect"), 30.0)
    steep = np.degrees(np.arctan(np.hypot(p, q))) >= FLAT_DETAIL_STEEP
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


def water_levels(log):
    """The bodies' levels from the log's line: "Water: ... flattened to their shore level (555.98, ... m)"."""
    line = next(message for message in log.infos if message.startswith("Water: "))
    return [float(level) for level in re.search(r"shore level \(([^)]*) m\)", line).group(1).split(", ")]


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
    """The README: water is one even tone, flat land's grey at its level: 197 on the Interlaken lakes, the
    grey the network gives the lakes' own nearly flat surface in the DEM without WATER; through BRIGHTNESS's
    curve like every tone."""
    lake = read(shaded_nodata(tmp_path, lakes))[0] == 0
    plain, water = shaded(tmp_path, INTERLAKEN, "plain"), shaded(tmp_path, INTERLAKEN, "water", water=lakes)
    assert np.all(water[lake] == INTERLAKEN_WATER) and abs(np.median(plain[lake]) - INTERLAKEN_WATER) <= 1
    light = shaded(tmp_path, INTERLAKEN, "light", water=lakes, brightness=0.4)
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
    here = read(shaded_nodata(tmp_path, lakes))[0] == 0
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


def test_a_preview_reads_and_fills_only_the_cells_it_needs(san_gabriel, models, tmp_path, monkeypatch):
    """The README: a preview "reads, fills and shades only what those cells need". A 100 x 100 preview of a
    3600 x 1929 DEM with holes: besides the one scan of every cell for the elevation range (whole rows),
    its reads and its fill of holes stay within a corner of the DEM around the extent."""
    source = str(tmp_path / "large.tif")
    gdal.Warp(source, san_gabriel, width=3600, height=1929, resampleAlg="bilinear", outputType=gdal.GDT_Float32,
              dstNodata=-9999, creationOptions=["TILED=YES"])
    dataset = gdal.Open(source, gdal.GA_Update)
    dataset.GetRasterBand(1).WriteArray(np.full((40, 3600), -9999, np.float32), 0, 1000)   # a strip of holes
    x0, cell, _, y0, _, _ = dataset.GetGeoTransform()
    dataset = None
    reads, filled = [], []
    read_array, fill_nodata = gdal.Band.ReadAsArray, gdal.FillNodata

    def counted_read(band, xoff=0, yoff=0, xsize=None, ysize=None, *args, **kwargs):
        reads.append((band.XSize, xoff, yoff, xsize or band.XSize, ysize or band.YSize))
        return read_array(band, xoff, yoff, xsize, ysize, *args, **kwargs)

    def counted_fill(band, *args, **kwargs):
        filled.append(band.XSize * band.YSize)
        return fill_nodata(band, *args, **kwargs)

    monkeypatch.setattr(gdal.Band, "ReadAsArray", counted_read)
    monkeypatch.setattr(gdal, "FillNodata", counted_fill)
    extent = (x0 + 1000 * cell, y0 - 1050 * cell, x0 + 1100 * cell, y0 - 950 * cell)
    shade_dem(source, str(tmp_path / "preview.tif"), models["lambert"], ShadeOptions(extent=extent, tile_size=256))
    cells = 3600 * 1929
    assert filled and sum(filled) < cells / 5, (filled, cells)
    windows = [read for read in reads if read[3] != read[0]]   # not whole rows: not the scan
    assert windows and sum(w * h for *_, w, h in windows) < cells / 5, sum(w * h for *_, w, h in windows)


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
