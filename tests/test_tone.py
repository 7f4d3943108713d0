"""The tone controls on tiny exact models (tests/onnx_graphs.py) and small DEMs, against the README's
formulas: fast enough for mutation testing (make mutants)."""
import math

import numpy as np
import pytest

from rasters import read, write_dem
from relief_shading_plugin.core import ShadeOptions, ShadingError, shade_dem
from shading import BLACK, WHITE, shade_dem_and_read

LAMBERT_FLAT = math.sin(math.radians(45))   # Lambert's law on flat land, light 45 degrees high


def egg_crate(tmp_path, amplitude=1000.0, size=120, name="dem"):
    """Bumps with every aspect and slopes from flat to steep (for the analytic model at 30 m cells)."""
    rows, cols = np.mgrid[0:size, 0:size]
    z = 2000 + amplitude * np.sin(cols / 6) * np.sin(rows / 6) + rows * 2.0
    return write_dem(tmp_path / f"{name}.tif", z), z


def tones(levels):
    return (levels - BLACK) / (WHITE - BLACK)


@pytest.mark.parametrize("contrast", [0.4, 1.7, 2.0])
def test_contrast_multiplies_the_departure_from_flat_lands_grey(models, tmp_path, contrast):
    source, _ = egg_crate(tmp_path)
    plain = shade_dem_and_read(source, models["lambert"], tmp_path, "plain").levels
    changed = shade_dem_and_read(source, models["lambert"], tmp_path, contrast=contrast).levels
    expected = np.clip(LAMBERT_FLAT + (tones(plain) - LAMBERT_FLAT) * contrast, 0, 1) * (WHITE - BLACK) + BLACK
    assert np.abs(changed - expected).max() <= 0.5 * contrast + 0.51
    assert np.std(changed) != pytest.approx(np.std(plain), rel=0.1)


@pytest.mark.parametrize("amount, contrast, z_range", [(0.7, 1.0, None), (-0.5, 1.3, None), (1.0, 1.0, (2500, 3000))])
def test_aerial_perspective_scales_the_departure_by_height(models, tmp_path, amount, contrast, z_range):
    """The README: the departure from flat land's grey times 2^(a (2h - 1)), h the cell's height in the
    DEM's elevation range or in Z_MIN - Z_MAX (clipped to it), with CONTRAST on top."""
    source, z = egg_crate(tmp_path)
    z_options = {"z_min": z_range[0], "z_max": z_range[1]} if z_range else {}
    plain = shade_dem_and_read(source, models["lambert"], tmp_path, "plain", **z_options).levels
    changed = shade_dem_and_read(source, models["lambert"], tmp_path, aerial_perspective=amount, contrast=contrast,
                                 **z_options).levels
    low, high = z_range or (z.min(), z.max())
    h = np.clip((z - low) / (high - low), 0, 1)
    gain = contrast * 2.0 ** (amount * (2 * h - 1))
    expected = np.clip(LAMBERT_FLAT + (tones(plain) - LAMBERT_FLAT) * gain, 0, 1) * (WHITE - BLACK) + BLACK
    assert np.abs(changed - expected).max() <= 0.5 * gain.max() + 0.51


def test_contrast_keeps_the_grey_of_flat_land_at_each_level_with_a_given_k_range(models, tmp_path):
    """The identity model shades every cell as flat land at its level: CONTRAST and AERIAL_PERSPECTIVE,
    which scale departures from that grey, leave it as it is (K 0.2 - 0.6, the flat grey of each level)."""
    source, _ = egg_crate(tmp_path)
    ranges = {"k_min": 0.2, "k_max": 0.6}
    plain = shade_dem_and_read(source, models["identity"], tmp_path, "plain", **ranges).levels
    strong = shade_dem_and_read(source, models["identity"], tmp_path, contrast=3.0, aerial_perspective=0.5,
                                **ranges).levels
    assert plain.std() > 10 and np.abs(strong - plain).max() <= 1


def test_brightness_after_a_contrast_that_passes_black_keeps_it_black(models, tmp_path):
    source, _ = egg_crate(tmp_path)
    plain = shade_dem_and_read(source, models["lambert"], tmp_path, "plain").levels
    changed = shade_dem_and_read(source, models["lambert"], tmp_path, contrast=4.0, brightness=0.5).levels
    stretched = np.clip(LAMBERT_FLAT + (tones(plain) - LAMBERT_FLAT) * 4.0, 0, 1)
    assert (stretched == 0).sum() > 1000 and np.all(changed[stretched == 0] == BLACK)
    expected = BLACK + (WHITE - BLACK) * stretched ** (2.0 ** -0.5)
    # half a grey level of the plain shading, times the contrast and the curve's steepest slope here
    assert np.abs(changed - expected)[(stretched > 0.1) & (stretched < 0.9)].max() <= 3.5


def test_a_flat_dem_keeps_its_grey_under_every_control(models, tmp_path):
    flat = write_dem(tmp_path / "flat.tif", np.full((80, 80), 300.0))
    for options in ({}, {"aerial_perspective": 1.0, "contrast": 3.0}, {"flat_detail": 1.0}):
        shading = shade_dem_and_read(flat, models["lambert"], tmp_path, **options).levels
        assert np.all(shading == round(LAMBERT_FLAT * (WHITE - BLACK) + BLACK)), options


@pytest.mark.parametrize("brightness", [0.8, -0.8])
def test_brightness_is_a_power_curve_that_keeps_black_and_white(models, tmp_path, brightness):
    """The identity model shades each cell with its elevation: a ramp from below Z_MIN to above Z_MAX
    holds black, white and every tone between."""
    ramp = write_dem(tmp_path / "ramp.tif", np.tile(np.linspace(-500.0, 1500.0, 300), (40, 1)))
    z = read(ramp)[0].astype(float)
    curved = shade_dem_and_read(ramp, models["identity"], tmp_path, z_min=0, z_max=1000, brightness=brightness).levels
    assert np.all(curved[z <= 0] == BLACK) and np.all(curved[z >= 1000] == WHITE)
    expected = BLACK + (WHITE - BLACK) * np.clip(z / 1000, 0, 1) ** (2.0 ** -brightness)
    assert np.abs(curved - expected).max() <= 0.51


def lambert(z, cell, azimuth=315.0, altitude=45.0, exaggeration=1.0):
    """Lambert's law on elevations z (rows north to south), light from `azimuth`, `altitude` degrees high."""
    down_rows, east = np.gradient(z, cell)
    east, north = east * exaggeration, -down_rows * exaggeration   # rise per metre towards the east and north
    az, alt = math.radians(azimuth), math.radians(altitude)
    # the normal (-east, -north, 1) against the light (sin az cos alt, cos az cos alt, sin alt)
    lit = -east * math.sin(az) * math.cos(alt) - north * math.cos(az) * math.cos(alt) + math.sin(alt)
    return lit / np.sqrt(1 + east ** 2 + north ** 2)


@pytest.mark.parametrize("azimuth", [315, 200])
def test_flat_detail_adds_analytic_detail_on_gentle_slopes_only(models, tmp_path, azimuth):
    """The README: FLAT_DETAIL adds Lambert's shading's departure from its flat tone (the run's azimuth, 45
    degrees high, slopes 4x exaggerated), at full weight up to 2 degrees, fading to none at 10."""
    rows, cols = np.mgrid[0:160, 0:160]
    # bumps of three heights side by side: gentle (under 1.5 degrees), mixed (up to 15), steep (up to 34)
    z = 500 + np.select([cols < 54, cols < 107], [6.0, 40.0], 200.0) * np.sin(cols / 5) * np.sin(rows / 5)
    source = write_dem(tmp_path / "dem.tif", z)
    ranges = {"z_min": 0, "z_max": 1000}
    plain = shade_dem_and_read(source, models["identity"], tmp_path, "plain", azimuth=azimuth, **ranges).levels
    detail = shade_dem_and_read(source, models["identity"], tmp_path, azimuth=azimuth, flat_detail=0.6, **ranges).levels
    down_rows, east = np.gradient(z, 30.0)
    slope = np.degrees(np.arctan(np.hypot(down_rows, east)))
    inner = np.zeros(z.shape, bool)
    inner[3:-3, 3:-3] = True
    apart = (np.abs(cols - 53.5) > 4) & (np.abs(cols - 106.5) > 4)   # away from where the bands meet
    gentle, steep = inner & apart & (slope <= 1.8), inner & apart & (slope >= 12)
    assert gentle.sum() > 3000 and steep.sum() > 1000
    expected = 0.6 * (lambert(z, 30.0, azimuth, 45.0, 4.0) - LAMBERT_FLAT) * (WHITE - BLACK)
    assert np.abs((detail - plain) - expected)[gentle].max() <= 1.5
    assert np.abs(detail - plain)[gentle].max() > 10
    unchanged = np.abs(detail - plain)[steep]   # but for rounding to grey levels
    assert unchanged.max() <= 1 and (unchanged == 0).mean() > 0.99
    visible = np.abs(expected) > 5
    weight = (detail - plain) / np.where(np.abs(expected) > 2, expected, 1)
    assert np.median(weight[gentle & visible]) == pytest.approx(1, abs=0.03), "full weight up to 2 degrees"
    faint = inner & apart & (slope < 0.8) & (np.abs(expected) > 2)   # the flattest: on average full weight too
    assert faint.sum() > 300 and weight[faint].mean() == pytest.approx(1, abs=0.05), weight[faint].mean()
    # between, a smoothstep (Hermite) fade from 1 to 0 over the slopes' tangents
    fading = inner & apart & visible & (slope > 3) & (slope < 9)
    gentle_tan, steep_tan = math.tan(math.radians(2)), math.tan(math.radians(10))
    t = (np.tan(np.radians(slope)) - gentle_tan) / (steep_tan - gentle_tan)
    assert fading.sum() > 300 and np.median(np.abs(weight - (1 - t * t * (3 - 2 * t)))[fading]) < 0.08


@pytest.mark.parametrize("name, value", [("aerial_perspective", -1.01), ("aerial_perspective", 1.01),
                                         ("contrast", 0.09), ("contrast", 10.01), ("brightness", -1.01),
                                         ("brightness", 1.01), ("flat_detail", -0.01), ("flat_detail", 1.01)])
def test_a_control_just_out_of_its_range_is_refused(models, tmp_path, name, value):
    source = write_dem(tmp_path / "dem.tif", np.arange(64 * 64, dtype=float).reshape(64, 64))
    with pytest.raises(ShadingError, match=f"{name.upper()} must lie between"):
        shade_dem(source, str(tmp_path / "out.tif"), models["lambert"], ShadeOptions(**{name: value}))


@pytest.mark.parametrize("name, value", [("aerial_perspective", -1), ("aerial_perspective", 1), ("contrast", 0.1),
                                         ("contrast", 10), ("brightness", -1), ("brightness", 1),
                                         ("flat_detail", 0), ("flat_detail", 1)])
def test_a_control_at_the_end_of_its_range_is_taken(models, tmp_path, name, value):
    source = write_dem(tmp_path / "dem.tif", np.arange(64 * 64, dtype=float).reshape(64, 64))
    shade_dem(source, str(tmp_path / "out.tif"), models["lambert"], ShadeOptions(**{name: value}))


def test_an_empty_elevation_range_is_refused(models, tmp_path):
    source = write_dem(tmp_path / "dem.tif", np.arange(64 * 64, dtype=float).reshape(64, 64))
    with pytest.raises(ShadingError, match=r"Z_MIN \(100\) must be smaller than Z_MAX \(100\); leave both empty to use "
                                           "the raster's own elevation range."):
        shade_dem(source, str(tmp_path / "out.tif"), models["lambert"], ShadeOptions(z_min=100, z_max=100))
