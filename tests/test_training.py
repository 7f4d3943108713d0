"""Training subproject: data preparation, sampler, network, metrics against the yardstick,
and the smoke model's export (torch vs onnxruntime, the plugin's loader). No QGIS needed."""
import json
import os
import subprocess
import sys
import warnings

import numpy as np
import onnx
import pytest

# torch has a CPU wheel for Python 3.11 only (requirements.txt): on Debian 13 and unstable training is left out
torch = pytest.importorskip("torch", reason="torch is not installed (its CPU wheel is for Python 3.11 only): the training tests need it")
from osgeo import gdal, osr

from relief_shading_plugin.core.errors import ShadingError
from relief_shading_plugin.core.model import load_model
from relief_shading_plugin.core.normalise import normalise_elevation
from relief_shading_plugin.core.tiling import TileGeometry
from training.config import ROOT, Config
from training.export import export
from training.bands import bandpass
from training.model import Shader, UNet, lambert, network
from training.pairs import TrainingSource, slope_degrees, training_range
from training.prepare import gdaldem_hillshades, prepare, write_geotiff
from training.loss import ShadingLoss
from training.sampling import Sampler, window_sums
from training.train import fit_detail_mix, main
from training.validate import Validator

gdal.UseExceptions()
osr.UseExceptions()
SHARED = os.path.join(ROOT, "..", "shared")
INTERLAKEN = os.path.join(SHARED, "data", "interlaken")
DEM, RELIEF = os.path.join(INTERLAKEN, "dem_dhm25_25m.tif"), os.path.join(INTERLAKEN, "relief_smr100_5m.tif")
TRAIN, VALIDATION = Config().sources[0]["train_region"], Config.validation_region
pytestmark = pytest.mark.skipif(not os.path.isdir(INTERLAKEN), reason="../shared/data/interlaken is absent")


def write_raster(path, array, origin, cell, epsg=2056, dtype=gdal.GDT_Float32):
    bands = array.shape[0] if array.ndim == 3 else 1
    ds = gdal.GetDriverByName("GTiff").Create(str(path), array.shape[-1], array.shape[-2], bands, dtype)
    ds.SetGeoTransform((origin[0], cell, 0, origin[1], 0, -cell))
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(epsg)
    ds.SetProjection(srs.ExportToWkt())
    for i, band in enumerate(array.reshape(bands, *array.shape[-2:])):
        ds.GetRasterBand(i + 1).WriteArray(band)
    ds.FlushCache()
    return str(path)


@pytest.fixture(scope="module")
def pair():
    return prepare(DEM, RELIEF, 10.0, TRAIN, VALIDATION)


def test_prepare_puts_the_pair_on_one_grid_with_relief_in_0_1(pair):
    assert pair.dem.shape == pair.relief.shape == (500, 825)
    assert pair.geotransform == (2628750.0, 10.0, 0.0, 1175000.0, 0.0, -10.0)
    assert 0.0 <= np.nanmin(pair.relief) and np.nanmax(pair.relief) <= 1.0 and np.nanmax(pair.relief) > 0.9
    assert pair.masks["train"][:, :625].all() and not pair.masks["train"][:, 625:].any()
    assert not (pair.masks["train"] & pair.masks["validation"]).any()
    assert pair.z_range == pytest.approx((559.499, 2005.513), abs=1e-3)   # the whole DEM file


@pytest.mark.parametrize("change, message", [
    ({"relief_origin": (2700000, 1175000)}, "do not overlap"),
    ({"relief_bands": 3}, "exactly one"),
    ({"relief_type": gdal.GDT_Int16}, "8-bit"),
    ({"cell_size": 40.0}, "cells across"),
    ({"train": (2600000, 1170000, 2635000, 1175000)}, "outside the data"),
])
def test_prepare_explains_what_does_not_fit(tmp_path, change, message):
    dem = write_raster(tmp_path / "dem.tif", np.random.rand(400, 400).astype(np.float32) * 100, (0, 4000), 10.0)
    relief_array = np.zeros((change.get("relief_bands", 1), 800, 800), np.uint8).squeeze()
    relief = write_raster(tmp_path / "relief.tif", relief_array, change.get("relief_origin", (0, 4000)), 5.0,
                          dtype=change.get("relief_type", gdal.GDT_Byte))
    train = change.get("train", (0, 0, 3000, 4000))
    if "outside" in message:
        train = (-1000, 0, 3000, 4000)
    with pytest.raises(ShadingError, match=message):
        prepare(dem, relief, change.get("cell_size", 10.0), train, (3000, 0, 4000, 4000))


def test_window_sums_match_brute_force():
    mask = np.random.default_rng(0).random((9, 7)) > 0.3
    sums = window_sums(mask, 3)
    assert sums.shape == (7, 5)
    assert all(sums[r, c] == mask[r:r + 3, c:c + 3].sum() for r in range(7) for c in range(5))


def test_sampler_stays_in_the_train_region_and_augments_as_the_paper(pair):
    cfg = Config(flat_tile_rate=0.3, flat_shift_rate=0.3, batch_size=16)
    sampler = Sampler([TrainingSource(pair, 1.0)], TileGeometry(256, 156), cfg, pair.z_range)
    assert (sampler.sources[0]["positions"][:, 1] + 256 <= 625).all()   # never a validation cell, even as input
    assert len(sampler.near_flat) and sampler.flat_tone == pytest.approx(0.77, abs=0.05)
    x, y, w = sampler.batch(np.random.default_rng(0))
    assert x.shape == y.shape == w.shape == (16, 1, 256, 256)   # the loss crops, after band-passing the target
    flat = [i for i in range(16) if x[i].max() == x[i].min()]
    assert flat and all(torch.all(y[i] == sampler.flat_tone) for i in flat)
    assert 0.0 <= x.min() and x.max() <= 1.0


def test_transposed_tiles_keep_elevation_and_relief_aligned(pair):
    geometry = TileGeometry(256, 156)
    plain = Sampler([TrainingSource(pair, 0.0)], geometry, Config(flat_tile_rate=0, flat_shift_rate=0, transpose_rate=0),
                    pair.z_range).tile(np.random.default_rng(5))
    swapped = Sampler([TrainingSource(pair, 0.0)], geometry, Config(flat_tile_rate=0, flat_shift_rate=0, transpose_rate=1),
                      pair.z_range).tile(np.random.default_rng(5))
    assert all(np.array_equal(a.T, b) for a, b in zip(plain, swapped))


def test_unet_is_fully_convolutional_and_shader_crops_and_clips():
    unet = UNet((4, 4, 8, 8, 8, 8)).eval()
    rates = [block[-1].p for block in unet.down]
    assert rates == sorted(rates) and rates[0] > 0                     # dropout everywhere, rising inwards
    with torch.no_grad():
        assert unet(torch.rand(2, 1, 256, 320)).shape == (2, 1, 256, 320)
        out = Shader(unet, 50)(torch.rand(1, 1, 256, 320) * 50)
    assert out.shape == (1, 1, 156, 220) and out.min() >= 0 and out.max() <= 1


def test_detail_loss_band_passes_as_the_yardstick_and_ignores_tone(pair):
    from scipy.ndimage import gaussian_filter
    geometry = TileGeometry(256, 156)
    loss = ShadingLoss(geometry, detail_weight=6.0)
    relief = np.nan_to_num(pair.relief[:256, :256]).astype(np.float32)
    target = torch.from_numpy(relief)[None, None]
    expected = gaussian_filter(relief.astype(np.float64), 1, truncate=3) - \
        gaussian_filter(relief.astype(np.float64), 8, truncate=3)
    got = bandpass(target, same=False)[0, 0].numpy()
    np.testing.assert_allclose(got, expected[24:-24, 24:-24], atol=1e-5)
    assert loss(target, target).item() == 0
    darker = loss(target - 0.1, target).item()
    assert darker == pytest.approx(0.01, rel=1e-4), "a change of tone costs its MSE only"
    blurred = torch.from_numpy(gaussian_filter(relief, 2))[None, None]
    plain = ShadingLoss(geometry, detail_weight=0.0)(blurred, target).item()
    assert loss(blurred, target).item() > 2 * plain, "lost detail costs more than its MSE"
    with pytest.raises(ShadingError, match="border of at least 24"):
        ShadingLoss(TileGeometry(128, 96), detail_weight=1.0)


def test_lambert_features_light_a_slope_facing_each_azimuth_fully():
    for azimuth in (225, 270, 315, 360):
        a = np.radians(azimuth)
        # the plane whose normal points at a light from `azimuth`, 45 degrees up
        p, q = torch.tensor(-np.sin(a)), torch.tensor(-np.cos(a))
        assert lambert(p, q, azimuth).item() == pytest.approx(1.0)
        assert lambert(p, q, azimuth + 180).item() == pytest.approx(0.0, abs=1e-7)


@pytest.mark.parametrize("coarse, broad", [(False, False), (True, False), (True, True)])
def test_slope_shading_starts_as_its_lambert_shading_with_no_edge_effects_in_the_crop(coarse, broad):
    cfg = Config(coarse_unet=coarse, broad_unet=broad, channels=(4, 8, 8, 8, 8) if coarse else (4, 4, 8, 8, 8, 8))
    net = network(cfg, (0.0, 1000.0)).eval()
    dem = gdal.Open(os.path.join(SHARED, "data", "dems", "san_gabriel_mountains_30m.tif")).ReadAsArray()
    z = torch.from_numpy(normalise_elevation(dem[:256, :320].astype(np.float64), float(dem.min()),
                                             float(dem.max()))[None, None])
    with torch.no_grad():
        out = Shader(net, 50)(z)
        p, q = torch.nn.functional.conv2d(torch.nn.functional.pad(z, (1, 1, 1, 1), mode="replicate"),
                                          net.gradient).split(1, 1)
        expected = (lambert(p, q, 315) + 0.07)[..., 50:-50, 50:-50].clamp(0, 1)
    assert out.shape == (1, 1, 156, 220) and expected.std() > 0.05
    assert torch.abs(out - expected).max() < 1e-5   # the mix's band-pass of a constant is 0 inside


def test_light_mix_is_fitted_to_the_train_regions_detail_only(pair):
    net = network(Config(), pair.z_range)
    weights = fit_detail_mix(net, [pair], pair.z_range)
    assert np.abs(weights).max() < 2, "small weights, not collinear ones cancelling"
    assert torch.equal(net.mix.weight.flatten(), torch.from_numpy(weights).float())
    rows, cols = pair.window("train")
    z = torch.from_numpy(normalise_elevation(pair.filled_dem()[rows, cols], *pair.z_range))[None, None]
    relief = bandpass(torch.from_numpy(np.nan_to_num(pair.relief[rows, cols])).float()[None, None])
    slopes = (slope_degrees(pair.dem[rows, cols], pair.cell_size) > 5) & ~np.isnan(pair.relief[rows, cols])
    slopes[:24], slopes[-24:], slopes[:, :24], slopes[:, -24:] = False, False, False, False   # zero padding
    with torch.no_grad():
        lights = net.slopes_and_lights(z)[1]
        r = [np.corrcoef(bandpass(image)[0, 0].numpy()[slopes], relief[0, 0].numpy()[slopes])[0, 1]
             for image in (lights[:, :1], net.mix(lights))]
    assert r[1] > r[0] + 0.03, f"the mix brings out more of the drawn detail than light from 315 alone: {r}"


def test_a_coarse_unet_needs_one_level_less():
    with pytest.raises(ValueError, match="channels needs 5 filter counts"):
        network(Config(coarse_unet=True, channels=(16, 16, 32, 32, 64, 64)), (0.0, 1.0))
    with pytest.raises(ValueError, match="plain U-Net"):
        network(Config(slope_features=False, coarse_unet=False, channels=(8, 16, 32, 64, 128)), (0.0, 1.0))
    paper = network(Config.load(os.path.join(ROOT, "training", "configs", "paper.json")), (0.0, 1.0))
    assert isinstance(paper, UNet) and paper.up[0].__class__.__name__ == "ConvTranspose2d"


def test_validation_figures_agree_with_the_yardstick(pair, tmp_path):
    validator = Validator(pair, 50, gdaldem_hillshades(pair))
    shading = validator.hillshades["gdaldem-multidir"] * 0.8 + 0.1 * validator.manual   # any shading
    path = str(tmp_path / "strip.tif")
    write_geotiff(path, shading.astype(np.float32), validator.geotransform, validator.srs_wkt)
    out = subprocess.run([sys.executable, os.path.join(SHARED, "eval", "interlaken_metrics.py"), path, "--json"],
                         capture_output=True, text=True, check=True)
    yardstick = json.loads(out.stdout)
    ours = validator.evaluate(shading)
    for key in ("r_relief", "r_detail", "flat_std", "ssim"):
        assert ours[key] == pytest.approx(yardstick["shading"][key], abs=1e-4)
        for name, figures in validator.baselines.items():
            assert figures[key] == pytest.approx(yardstick[name][key], abs=1e-4)


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke")
    main(["--smoke", "--out", str(out)])
    return out


@pytest.mark.slow
def test_smoke_training_writes_checkpoint_pictures_and_model(smoke):
    for name in ("checkpoint.pt", "loss.png", "validation.png", "summary.json", "smoke_test.onnx"):
        assert (smoke / name).is_file(), name
    summary = json.loads((smoke / "summary.json").read_text())
    assert summary["steps"] == 6 and np.isfinite(summary["final"]["mse"])


@pytest.mark.slow
def test_exported_model_matches_torch_on_a_real_dem_and_loads_in_the_plugin(smoke):
    import onnxruntime
    dem = gdal.Open(os.path.join(SHARED, "data", "dems", "san_gabriel_mountains_30m.tif")).ReadAsArray()
    tile = dem[100:260, 300:492].astype(np.float64)                     # 160 x 192, multiples of 32
    x = normalise_elevation(tile, float(dem.min()), float(dem.max()))[None, None]
    state = torch.load(smoke / "checkpoint.pt", weights_only=False)
    unet = network(Config(**state["config"]), state["z_range"])   # the default: with slope features
    unet.load_state_dict(state["ema_model"])
    with torch.no_grad():
        expected = Shader(unet, 50).eval()(torch.from_numpy(x)).numpy()
    session = onnxruntime.InferenceSession(str(smoke / "smoke_test.onnx"), providers=["CPUExecutionProvider"])
    got = session.run(["shading"], {"elevation": x})[0]
    assert got.shape == (1, 1, 60, 92)
    assert np.abs(got - expected).max() <= 1e-4
    assert expected.std() > 0                                           # a real shading, not a constant
    model = load_model(str(smoke / "smoke_test.onnx"))
    meta = model.metadata
    assert (meta["input_tile_size"], meta["output_tile_size"], meta["cell_size_m"]) == ("160", "60", "10")
    assert meta["attribution"] == "Source: Federal Office of Topography swisstopo"
    assert meta["training_steps"] == "6" and meta["width"] == "4" and len(meta["z_range"].split()) == 2


@pytest.mark.slow
def test_the_learning_curve_has_a_line_per_run_and_a_point_per_validation(smoke, tmp_path):
    from training.curve import curves, main as draw_curve
    by_region, multidirectional = curves([str(smoke), str(smoke)], ["one", "two"])
    summary = json.loads((smoke / "summary.json").read_text())
    assert set(by_region) == set(summary["baselines"]) == set(multidirectional)
    for region, runs in by_region.items():
        assert set(runs) == {"one", "two"}
        assert runs["one"]["edge_energy"] == [(v["step"], v["by_region"][region]["edge_energy"])
                                              for v in summary["validation"]]
    draw_curve([str(smoke), "--out", str(tmp_path / "curve.png")])
    assert gdal.Open(str(tmp_path / "curve.png")).RasterXSize > 500
    with pytest.raises(SystemExit):
        draw_curve([str(smoke), "--labels", "a", "b", "--out", str(tmp_path / "x.png")])


@pytest.mark.slow
def test_the_export_warns_of_nothing_and_writes_one_self_contained_file(smoke, tmp_path):
    path = tmp_path / "model.onnx"
    with warnings.catch_warnings():
        warnings.simplefilter("error")   # torch's TorchScript exporter, for one, is deprecated
        export(str(smoke / "checkpoint.pt"), str(path))
    assert os.listdir(tmp_path) == ["model.onnx"]            # the weights inside, no .data file beside it
    assert not any(node.metadata_props for node in onnx.load(str(path)).graph.node)   # no stack traces


def tile_extents(sampler, pairs, size=256):
    """(xmin, ymin, xmax, ymax) of every input tile the sampler can draw, per pair."""
    for source, (pair, *_) in zip(sampler.sources, pairs):
        x0, cell, _, y0, _, _ = pair.geotransform
        r, c = source["positions"][:, 0], source["positions"][:, 1]
        yield x0 + c * cell, y0 - (r + size) * cell, x0 + (c + size) * cell, y0 - r * cell


@pytest.mark.parametrize("holdout", [None, 0, 1, 2])
def test_training_tiles_never_touch_the_validation_region_or_a_held_out_fold(holdout):
    """Both DEM sources train west of E 2 635 000 only; a held-out fold is left out by whole input tiles."""
    from training.regions import fold_region, training_pairs
    cfg = Config(holdout=holdout)
    pairs, validation = training_pairs(cfg)
    sampler = Sampler(pairs, TileGeometry(256, 156), cfg, training_range([source.pair for source in pairs]))
    for xmin, ymin, xmax, ymax in tile_extents(sampler, pairs):
        assert (xmax <= 2635000).all()
        if holdout is not None:
            _, fold_min, _, fold_max = fold_region(cfg, holdout)
            assert ((ymax <= fold_min) | (ymin >= fold_max)).all()
    covered = {"dem_dhm25_25m.tif", "dem_terraintiles_25m.tif"} if holdout != 0 else {"dem_terraintiles_25m.tif"}
    name = "yardstick strip" if holdout is None else f"fold {holdout}"
    softened = {f"{name}, dem_dhm25_25m.tif softened to {metres} m" for metres in cfg.softened_validation}
    assert set(validation) == ({f"{name}, dem_dhm25_25m.tif"} | softened if holdout is None
                               else {f"{name}, {dem}" for dem in covered} | (softened if holdout != 0 else set()))
    assert sum(len(source["positions"]) for source in sampler.sources) > 10000


@pytest.mark.parametrize("broad", [False, True])
def test_a_broad_unet_draws_nothing_finer_than_the_detail_band_so_its_cells_never_show(broad):
    """With `broad_unet`, what the coarse U-Net adds is blurred to 80 m: no kinks of its 2 x 2 cells."""
    net = network(Config(broad_unet=broad), (0.0, 1000.0)).eval()
    torch.manual_seed(0)
    torch.nn.init.normal_(net.unet.head.weight, std=3.0)   # a U-Net that draws something
    dem = gdal.Open(os.path.join(SHARED, "data", "dems", "san_gabriel_mountains_30m.tif")).ReadAsArray()
    z = torch.from_numpy(normalise_elevation(dem[:256, :256].astype(np.float64), float(dem.min()),
                                             float(dem.max()))[None, None])
    with torch.no_grad():
        mix = net.mix(net.slopes_and_lights(z)[1])
        drawn = (net(z) - mix)[0, 0, 50:-50, 50:-50]   # beyond the light mix
    kinks = (drawn[2:] - 2 * drawn[1:-1] + drawn[:-2]).abs().max() / drawn.abs().max()
    assert (kinks < 0.02) if broad else (kinks > 0.06)   # measured: 0.006 and 0.30


def test_a_softened_tile_keeps_its_landforms_and_loses_its_crests(pair):
    """Area-averaging and resampling back keeps a plane exactly and the broad forms of real terrain, takes
    most of its edge contrast away, and leaves the share of tiles it should crisp."""
    from scipy.ndimage import gaussian_filter
    from training.degrade import Softening, area_average, resample_back, soften
    rows, cols = np.mgrid[0:256, 0:256]
    plane = 3.0 * rows + 2.0 * cols
    for block, phase, order in [(2, 1, 3), (5, 0, 1), (12, 7, 3)]:
        coarse, r, c = area_average(plane, block, phase)
        assert np.abs(resample_back(coarse, r, c, plane.shape, order) - plane)[64:-64, 64:-64].max() < 0.02
    dem = pair.dem[:256, :256].astype(np.float32)
    edge = lambda z: (gaussian_filter(z, 0.5) - gaussian_filter(z, 2))[32:-32, 32:-32].std()
    broad = lambda z: gaussian_filter(z, 16)[32:-32, 32:-32]
    soft = soften(dem, np.random.default_rng(3), 10.0, Softening(rate=1.0, coarsest_m=(100, 100), noise_m=(0, 0),
                                                                  rounded_rate=0.0))
    assert soft.dtype == dem.dtype
    assert edge(soft) < 0.5 * edge(dem) and np.abs(broad(soft) - broad(dem)).mean() < 3.0
    rounded = soften(dem, np.random.default_rng(3), 10.0, Softening(rate=1.0, rounded_rate=1.0))
    assert np.all(rounded == np.round(rounded)) and not np.all(dem == np.round(dem))
    rng = np.random.default_rng(4)
    crisp = sum(soften(dem, rng, 10.0, Softening(rate=0.5)) is dem for _ in range(200))
    assert 70 < crisp < 130


def test_the_detail_gain_starts_as_the_broad_unets_shading_and_turns_the_detail_up_and_down():
    cfg = Config(detail_gain=4)
    gained, plain = (network(c, (0.0, 1000.0)).eval() for c in (cfg, Config()))
    plain.load_state_dict({k: v for k, v in gained.state_dict().items() if not k.startswith("detail_gain.")})
    z = torch.from_numpy(np.cumsum(np.random.default_rng(5).normal(size=(1, 1, 128, 128)), 2).astype(np.float32)) / 50
    with torch.no_grad():
        assert torch.allclose(gained(z), plain(z), atol=1e-5)
        before = bandpass(gained(z))[..., 24:-24, 24:-24].std().item()
        gained.detail_gain.net[-1].bias.copy_(torch.tensor([1.0, 0.0]))   # e times the detail
        after = bandpass(gained(z))[..., 24:-24, 24:-24].std().item()
    assert after == pytest.approx(before * np.e, rel=0.1)
    with pytest.raises(ValueError, match="needs broad"):
        network(Config(detail_gain=4, broad_unet=False), (0.0, 1000.0))


@pytest.mark.parametrize("pointwise", [False, True])
def test_the_detail_drawer_starts_as_the_shading_it_is_given_and_draws_only_where_the_output_needs_it(pointwise):
    """Zero at first (the gained network's shading exactly); once drawing, its output on the tile's
    central crop is the same whether it draws the whole tile (training) or only the crop (export)."""
    drawing, plain = (network(Config(detail_gain=4, draw=draw, draw_pointwise=pointwise), (0.0, 1000.0)).eval()
                      for draw in (6, 0))
    kernels = {m.kernel_size for m in drawing.drawer.net if isinstance(m, torch.nn.Conv2d)}
    assert kernels == ({(1, 1)} if pointwise else {(3, 3), (1, 1)})
    plain.load_state_dict({k: v for k, v in drawing.state_dict().items() if not k.startswith("drawer.")})
    z = torch.from_numpy(np.cumsum(np.random.default_rng(6).normal(size=(1, 1, 256, 256)), 2).astype(np.float32)) / 50
    with torch.no_grad():
        assert torch.equal(drawing(z), plain(z))
        torch.nn.init.normal_(drawing.drawer.net[-1].weight, std=0.3)
        whole = drawing(z)
        assert (whole - plain(z)).abs().max() > 0.01
        assert torch.allclose(drawing(z, 50), whole[..., 50:-50, 50:-50], atol=1e-6)


def test_the_drawers_curvature_is_negative_on_ridges_and_positive_in_valleys():
    from training.detail import curvatures
    rows, cols = np.mgrid[0:64, 0:64].astype(np.float32)
    ridge = torch.from_numpy(-np.abs(cols - 32) * 0.5)[None, None]      # a crest along column 32
    slopes, _ = network(Config(draw=4), (0.0, 10.0)).slopes_and_lights(ridge)
    curvature = curvatures(slopes)
    assert curvature.shape == (1, 2, 64, 64)
    assert (curvature[0, :, 16:48, 31:34] < -0.05).all()                # on the crest
    assert curvature[0, :, 16:48, 8:24].abs().max() < 1e-4              # on the planes either side
    valley = curvatures(-slopes)
    assert torch.allclose(valley, -curvature)


def test_the_l1_norm_weighs_errors_by_their_size_not_their_square(pair):
    geometry = TileGeometry(256, 156)
    target = torch.zeros(1, 1, 256, 256)
    off = torch.full((1, 1, 256, 256), 0.5)
    mse, l1 = (ShadingLoss(geometry, 0.0, norm=norm)(off, target).item() for norm in ("mse", "l1"))
    assert (mse, l1) == pytest.approx((0.25, 0.5))
    with pytest.raises(ShadingError, match="norm"):
        ShadingLoss(geometry, 0.0, norm="l2")


def test_cross_validation_averages_over_folds_then_seeds_and_per_dem():
    from training.crossval import KEYS, aggregate, validated_dems
    def fold(k, seed, dems):
        by_region = {f"fold {k}, {dem}": {key: 0.1 * k + seed + (1 if "softened" in dem else 0) for key in KEYS}
                     for dem in dems}
        return {"validation": [{"step": 500, "by_region": by_region}],
                "baselines": {name: {"gdaldem-multidir": {key: 0.5 for key in KEYS}} for name in by_region}}
    soft = "dem_dhm25_25m.tif softened to 50 m"
    dems = [["tt.tif"], ["tt.tif", "dem_dhm25_25m.tif", soft], ["tt.tif", "dem_dhm25_25m.tif", soft]]
    summaries = {seed: [fold(k, seed, dems[k]) for k in range(3)] for seed in (1, 2)}
    assert validated_dems(summaries) == ["tt.tif", "dem_dhm25_25m.tif", soft]
    every = aggregate(summaries)[500]["r_relief"]
    assert every["min"] == pytest.approx(np.mean([1.0, (1.1 * 2 + 2.1) / 3, (1.2 * 2 + 2.2) / 3]))
    assert every["max"] - every["min"] == pytest.approx(1.0)
    softened = aggregate(summaries, soft)[500]
    assert softened["r_relief"]["mean"] == pytest.approx(np.mean([2.15, 3.15]))   # folds 1 and 2 only
    assert softened["lead r_relief"]["mean"] == pytest.approx(np.mean([2.15, 3.15]) - 0.5)
