"""The cartographer's controls in the core, on real DEMs with the shipped network: tone, every control
in any window, a preview extent, cells from the map scale, and where the network runs (WATER:
test_controls_water.py)."""
import math
import os

import numpy as np
import onnxruntime
import pytest
from osgeo import gdal
from scipy import ndimage

from rasters import INTERLAKEN, assert_as_in_the_whole_run, dem, read, write_dem
from recorder import Recorder
from relief_shading_plugin.core import ShadeOptions, ShadingError, shade_dem
from relief_shading_plugin.core.model import (CPU_PROVIDER, GPU_PROVIDERS, execution_providers,
                                              model_for_map_scale, shipped_models)
from relief_shading_plugin.core.scale import cell_size_for_scale
from relief_shading_plugin.core.slope import horn_gradients
from shading import BLACK, NETWORK, WHITE, shade_dem_and_read

gdal.UseExceptions()

TONES = {"aerial_perspective": 0.6, "contrast": 1.5, "brightness": 0.4, "flat_detail": 1.0}
# the README's figures, stated here rather than taken from the code under test
FLAT_GREY = (1 + 254 * 0.77, 1 + 254 * 0.80)   # "the network's grey of flat land ... 0.77 - 0.80", as grey levels
FLAT_DETAIL_STEEP = 10.0      # degrees: "fading smoothly to none at 10°"


@pytest.fixture(scope="module")
def helens():
    return dem("mount_st_helens_volcano_30m")


@pytest.fixture(scope="module")
def helens_default(helens, tmp_path_factory):
    return shade_dem_and_read(helens, NETWORK, tmp_path_factory.mktemp("default")).levels


def test_empty_or_neutral_controls_leave_the_shading_as_it_is(helens, helens_default, tmp_path):
    neutral = shade_dem_and_read(helens, NETWORK, tmp_path, aerial_perspective=0, contrast=1, brightness=0,
                                 flat_detail=0, device="auto").levels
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
    whole = shade_dem_and_read(source, NETWORK, tmp_path, "whole", **options).levels
    assert np.array_equal(shade_dem_and_read(source, NETWORK, tmp_path, "windows", window=97, **options).levels, whole)
    plain = shade_dem_and_read(source, NETWORK, tmp_path, "plain", azimuth=azimuth).levels
    assert not np.array_equal(plain, whole), "the control acts"


def departure(shading, z, quantile):
    """Local contrast (std of shading minus its 9-cell mean) in the cells above the `quantile` of z."""
    detail = shading - ndimage.uniform_filter(shading.astype(float), 9)
    high = z >= np.quantile(z, quantile)
    return detail[high].std() if quantile > 0.5 else detail[z <= np.quantile(z, quantile)].std()


@pytest.mark.parametrize("amount", [0.6, -0.6])
def test_aerial_perspective_crisps_peaks_and_lets_valleys_recede(tmp_path, amount):
    source = dem("san_gabriel_mountains_30m")
    z = read(source)[0].astype(float)
    plain = shade_dem_and_read(source, NETWORK, tmp_path, "plain").levels
    aerial = shade_dem_and_read(source, NETWORK, tmp_path, aerial_perspective=amount).levels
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
    plain = shade_dem_and_read(source, NETWORK, tmp_path, "plain").levels
    changed = shade_dem_and_read(source, NETWORK, tmp_path, **control).levels
    assert FLAT_GREY[0] - 2 < plain.mean() < FLAT_GREY[1] + 2
    assert abs(changed.mean() - plain.mean()) < 1.5 and (changed == WHITE).mean() < 0.001, changed.mean()
    if "contrast" in control:
        assert np.std(changed) > 1.8 * np.std(plain)
    else:   # the plain's lowest cells flatten or sharpen opposite to its highest
        assert not np.array_equal(changed, plain)


def test_contrast_strengthens_the_relief_of_mountains(lakes, tmp_path):
    water = shade_dem_and_read(INTERLAKEN, NETWORK, tmp_path, "water", water=lakes).levels
    strong = shade_dem_and_read(INTERLAKEN, NETWORK, tmp_path, "strong", water=lakes, contrast=2.0).levels
    lake = shade_dem_and_read(INTERLAKEN, NETWORK, tmp_path, "lakes_nodata", water=lakes, water_nodata=True).levels == 0
    assert np.std(strong[~lake]) > 1.6 * np.std(water[~lake])


def test_brightness_lightens_the_middle_tones(helens, helens_default, tmp_path):
    light = shade_dem_and_read(helens, NETWORK, tmp_path, brightness=0.4).levels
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
    lowland_detail = shade_dem_and_read(lowland, NETWORK, tmp_path, flat_detail=1.0).levels
    assert np.std(lowland_detail) > 2 * np.std(shade_dem_and_read(lowland, NETWORK, tmp_path, "plain").levels)
    plain = shade_dem_and_read(mountains, NETWORK, tmp_path, "plain_m").levels
    detail = shade_dem_and_read(mountains, NETWORK, tmp_path, "detail_m", flat_detail=1.0).levels
    p, q = horn_gradients(np.pad(read(mountains)[0].astype(float), 1, mode="reflect", reflect_type="odd"), 30.0)
    steep = np.degrees(np.arctan(np.hypot(p, q))) >= FLAT_DETAIL_STEEP
    assert steep.mean() > 0.5 and np.array_equal(detail[steep], plain[steep])
    assert not np.array_equal(detail[~steep], plain[~steep])


@pytest.mark.parametrize("azimuth", [None, 200])
def test_a_preview_extent_shades_those_cells_as_the_whole_run(helens, tmp_path, azimuth):
    """Mount St Helens has holes, so the preview's fill of only its own cells is checked too."""
    whole = shade_dem_and_read(helens, NETWORK, tmp_path, "whole", azimuth=azimuth).levels
    x0, cell, _, y0, _, _ = gdal.Open(helens).GetGeoTransform()
    extent = (x0 + 50 * cell + 7, y0 - 300 * cell - 3, x0 + 250 * cell - 5, y0 - 100 * cell + 2)
    log = Recorder()
    path = str(tmp_path / "preview.tif")
    shade_dem(helens, path, NETWORK, ShadeOptions(azimuth=azimuth, extent=extent), log)
    preview, dataset = read(path)
    assert dataset.GetGeoTransform() == (x0 + 50 * cell, cell, 0, y0 - 99 * cell, 0, -cell)
    assert_as_in_the_whole_run(preview, whole[99:301, 50:250])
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
