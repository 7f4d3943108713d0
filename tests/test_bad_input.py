"""Bad input: a clear error naming the problem and the fix, and nothing left behind."""
import glob
import os
import subprocess
import sys

import numpy as np
import onnx
import onnxruntime
import pytest
from onnx import TensorProto, helper

from qgis.core import QgsProcessingException, QgsProcessingFeedback

from odd_inputs import MID_RUN, ODD_INPUTS, odd_input, sentence
from onnx_graphs import METADATA, identity_crop, save
from processing_run import run
from qgis_run import shade as shade_from_the_shell
from rasters import cut_short, dem, end_of_tiles, read, tiled_copy, write_dem
from recorder import Recorder
from relief_shading_plugin.core import Cancelled, Report, ShadeOptions, ShadingError, load_model, shade_dem
from shading import LAMBERT


def fails(source, out_dir, message, model=LAMBERT, **options):
    output = out_dir / "out.tif"
    with pytest.raises(ShadingError, match=message):
        shade_dem(str(source), str(output), model, ShadeOptions(**options))
    assert not output.exists()


def test_missing_input(out_dir):
    fails("/nowhere/dem.tif", out_dir, "cannot be read as a raster")


def test_input_that_is_not_a_raster(tmp_path, out_dir):
    text = tmp_path / "notes.tif"
    text.write_text("not a raster")
    fails(text, out_dir, "cannot be read as a raster")


def test_band_that_does_not_exist(san_gabriel, out_dir):
    fails(san_gabriel, out_dir, "has 1 band.*band 2 does not exist", band=2)


def test_all_nodata(tmp_path, out_dir):
    fails(write_dem(tmp_path / "empty.tif", np.full((50, 60), -9999), nodata=-9999), out_dir, "holds no data")


def test_constant_raster_shades_an_even_grey(tmp_path, out_dir):
    flat = write_dem(tmp_path / "flat.tif", np.full((70, 90), 432.0))
    shade_dem(flat, str(out_dir / "out.tif"), LAMBERT)
    shading = read(out_dir / "out.tif")[0]
    assert shading.min() == shading.max() and 1 <= shading.min() <= 255


def test_raster_smaller_than_a_tile_is_shaded(san_gabriel, tmp_path, out_dir):
    from rasters import crop_dem
    tiny = crop_dem(san_gabriel, tmp_path / "tiny.tif", 500, 300, 7, 5)
    shade_dem(tiny, str(out_dir / "out.tif"), LAMBERT, ShadeOptions(tile_size=256))
    shading = read(out_dir / "out.tif")[0]
    assert shading.shape == (5, 7) and shading.min() >= 1 and shading.std() > 0


@pytest.mark.parametrize("k_min, k_max, message", [(0.5, 0.5, "smaller than K_MAX"), (0.8, 0.2, "smaller than"),
                                                   (-0.1, 1, "between 0 and 1"), (0, 1.5, "between 0 and 1")])
def test_bad_k_range(san_gabriel, out_dir, k_min, k_max, message):
    fails(san_gabriel, out_dir, message, k_min=k_min, k_max=k_max)


def test_bad_z_range(san_gabriel, out_dir):
    fails(san_gabriel, out_dir, r"Z_MIN \(900.0\) must be smaller than Z_MAX \(300.0\)", z_min=900.0, z_max=300.0)
    fails(san_gabriel, out_dir, "Give both Z_MIN and Z_MAX", z_min=100.0)


def test_negative_cell_size(san_gabriel, out_dir):
    fails(san_gabriel, out_dir, "CELL_SIZE must be a positive number", cell_size=-30.0)


def test_unwritable_output(san_gabriel, tmp_path):
    with pytest.raises(ShadingError, match="does not exist or is not writable"):
        shade_dem(san_gabriel, str(tmp_path / "missing" / "out.tif"), LAMBERT)
    with pytest.raises(ShadingError, match="must be a GeoTIFF"):
        shade_dem(san_gabriel, str(tmp_path / "out.png"), LAMBERT)


def test_cancelled_run_leaves_nothing(san_gabriel, out_dir):
    class CancelAfterFirstTile(Report):
        tiles = 0

        def progress(self, fraction):
            self.tiles += 1

        def cancelled(self):
            return self.tiles >= 1

    with pytest.raises(Cancelled):
        shade_dem(san_gabriel, str(out_dir / "out.tif"), LAMBERT, ShadeOptions(tile_size=256),
                  CancelAfterFirstTile())
    assert os.listdir(out_dir) == []


def broken_models():
    """(name, model, message) for models that break the contract in one way each."""
    no_crop = identity_crop(border=0, output_tile_size=156)
    three_bands = helper.make_model(helper.make_graph(
        [helper.make_node("Identity", ["x"], ["y"])], "g",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, ["N", 3, "H", "W"])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, ["N", 3, "H", "W"])]))
    helper.set_model_props(three_bands, {k: str(v) for k, v in METADATA.items()})
    no_metadata = identity_crop()
    del no_metadata.metadata_props[:]
    odd_tiles = identity_crop(input_size=250)
    return [("no_crop", no_crop, r"returns a \(1, 1, 256, 256\) tile.*promise \(1, 1, 156, 156\)"),
            ("three_bands", three_bands, r"must be float32 N x 1 x H x W"),
            ("no_metadata", no_metadata, "lacks the metadata name, description"),
            ("odd_tiles", odd_tiles, "not a multiple of 32")]


@pytest.mark.parametrize("name, model, message", broken_models(), ids=[b[0] for b in broken_models()])
def test_model_that_breaks_the_contract(san_gabriel, tmp_path, out_dir, name, model, message):
    fails(san_gabriel, out_dir, message, model=save(model, tmp_path, name))


def test_missing_and_corrupt_model(san_gabriel, tmp_path, out_dir):
    fails(san_gabriel, out_dir, "does not exist", model=str(tmp_path / "absent.onnx"))
    corrupt = tmp_path / "corrupt.onnx"
    corrupt.write_bytes(onnx.load(LAMBERT).SerializeToString()[:200])
    fails(san_gabriel, out_dir, "is not a readable ONNX model", model=str(corrupt))


CONTRACT_METADATA = {"name", "description", "input_tile_size", "output_tile_size", "cell_size_m", "light_azimuth",
                     "k_min", "k_max", "attribution", "license"}   # the README's model contract
NETWORKS = sorted(glob.glob(os.path.join(os.path.dirname(LAMBERT), "neural_*.onnx")))


@pytest.mark.parametrize("path", NETWORKS, ids=[os.path.basename(path)[:-5] for path in NETWORKS])
def test_the_shipped_networks_fit_the_contract(path, san_gabriel):
    """The README's contract and the model card: one float32 input N x 1 x H x W, one output, the central
    crop (256 -> 156 cells on 10 m, 192 -> 92 on 25 m: a border of 50) with shading in [0, 1], light from
    315 degrees, the metadata named; any H and W that are multiples of 32, a batch of two tiles as each alone."""
    assert len(NETWORKS) == 2
    graph = onnx.load(path, load_external_data=False)
    (given,), (shading,) = graph.graph.input, graph.graph.output
    for tensor in (given, shading):
        assert tensor.type.tensor_type.elem_type == TensorProto.FLOAT
        assert len(tensor.type.tensor_type.shape.dim) == 4 and tensor.type.tensor_type.shape.dim[1].dim_value == 1
    metadata = {prop.key: prop.value for prop in graph.metadata_props}
    assert CONTRACT_METADATA <= set(metadata)
    coarse = path.endswith("_25m.onnx")
    size, crop = (192, 92) if coarse else (256, 156)
    assert (metadata["input_tile_size"], metadata["output_tile_size"], metadata["light_azimuth"]) == \
        (str(size), str(crop), "315")
    assert float(metadata["cell_size_m"]) == (25 if coarse else 10)
    session = onnxruntime.InferenceSession(path, providers=["CPUExecutionProvider"])
    z = read(san_gabriel)[0][:320, :288].astype(np.float32)
    tiles = np.stack([z[:size, :size], z[320 - size:, 288 - size:]])[:, None]
    tiles = (tiles - z.min()) / (z.max() - z.min())
    both = session.run(None, {given.name: tiles})[0]
    assert both.shape == (2, 1, crop, crop) and both.min() >= 0 and both.max() <= 1 and both.std() > 0.02
    alone = session.run(None, {given.name: tiles[1:]})[0]
    np.testing.assert_allclose(both[1:], alone, atol=1e-5)
    larger = session.run(None, {given.name: np.pad(tiles[:1], ((0, 0), (0, 0), (0, 64), (0, 32)), mode="reflect")})[0]
    assert larger.shape == (1, 1, crop + 64, crop + 32)


def test_missing_onnxruntime_names_the_install_command():
    code = ("import sys; sys.modules['onnxruntime'] = None\n"
            "from relief_shading_plugin.core import load_model, ShadingError\n"
            "try:\n    load_model('models/analytic_lambert.onnx')\n"
            "except ShadingError as error:\n    print(error)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "needs the Python package onnxruntime" in done.stdout
    assert f"run: {sys.exec_prefix}/bin/python3 -m pip install" in done.stdout
    assert f"onnxruntime numpy=={np.__version__}" in done.stdout


def test_int8_sibling_is_used_where_the_cpu_runs_it_faster(tmp_path):
    from relief_shading_plugin.core.model import fast_int8_cpu, model_file
    float_model = save(identity_crop(), tmp_path, "shading")
    with pytest.raises(ShadingError, match="has no int8 version"):
        model_file(float_model, "int8")
    assert model_file(float_model, "auto") == float_model
    int8_model = save(identity_crop(), tmp_path, "shading.int8")
    assert model_file(float_model, "auto") == (int8_model if fast_int8_cpu() else float_model)
    assert model_file(float_model, "float") == float_model and model_file(float_model, "int8") == int8_model
    with pytest.raises(ShadingError, match="is not one of auto, float, int8"):
        model_file(float_model, "fp16")


def _spellings(dem_path, tmp_path):
    """The DEM's own path, another spelling of it, a symlink and a hard link to it."""
    link, hard = tmp_path / "link.tif", tmp_path / "hard.tif"
    link.symlink_to(dem_path)
    os.link(dem_path, hard)
    return {"same path": dem_path, "other spelling": str(tmp_path / "." / ".." / tmp_path.name / "dem.tif"),
            "symlink": str(link), "hard link": str(hard)}


@pytest.mark.parametrize("spelling", ["same path", "other spelling", "symlink", "hard link"])
def test_output_never_replaces_the_input(san_gabriel, tmp_path, spelling):
    dem_path = str(tmp_path / "dem.tif")
    with open(san_gabriel, "rb") as source, open(dem_path, "wb") as copy:
        copy.write(source.read())
    before = open(dem_path, "rb").read()
    output = _spellings(dem_path, tmp_path)[spelling]
    with pytest.raises(ShadingError, match="is the input DEM .*would destroy it. Choose another output"):
        shade_dem(dem_path, output, LAMBERT)
    assert open(dem_path, "rb").read() == before
    assert not [name for name in os.listdir(tmp_path) if "partial" in name]


def test_output_never_replaces_a_file_of_a_vrt(san_gabriel, tmp_path):
    """A VRT's source raster is part of the input too (a copy: never aim a test's output at shared data)."""
    from osgeo import gdal
    gdal.UseExceptions()
    source, vrt = tmp_path / "dem.tif", str(tmp_path / "dem.vrt")
    source.write_bytes(open(san_gabriel, "rb").read())
    before = source.read_bytes()
    gdal.BuildVRT(vrt, [str(source)])
    with pytest.raises(ShadingError, match="is the input DEM"):
        shade_dem(vrt, str(source), LAMBERT)
    assert source.read_bytes() == before


def test_output_never_replaces_the_model(san_gabriel, tmp_path, models):
    model = tmp_path / "model.tif"   # a model named .tif, so only the same-file check can stop it
    model.write_bytes(open(models["lambert"], "rb").read())
    before = model.read_bytes()
    with pytest.raises(ShadingError, match="is the model file"):
        shade_dem(san_gabriel, str(model), str(model))
    assert model.read_bytes() == before


def test_cell_size_far_finer_than_the_dem_is_refused(san_gabriel, out_dir):
    """0.5 m cells on a 30 m DEM would start 2.8e9 cells of work and add no terrain."""
    fails(san_gabriel, out_dir, r"CELL_SIZE 0.5 m is more than 4 times finer than the DEM's cells of 30 m.*"
                                r"at least 7.5 m", cell_size=0.5)
    shade_dem(san_gabriel, str(out_dir / "out.tif"), LAMBERT, ShadeOptions(cell_size=7.5))   # the limit runs


def test_a_raster_too_small_to_shade_meaningfully_is_named(san_gabriel, tmp_path, out_dir):
    from rasters import crop_dem
    report = Recorder()
    shade_dem(crop_dem(san_gabriel, tmp_path / "tiny.tif", 500, 300, 7, 5), str(out_dir / "out.tif"), LAMBERT,
              report=report)
    assert any("only 7 x 5 cells: too small" in w for w in report.warnings)
    report = Recorder()
    shade_dem(san_gabriel, str(out_dir / "out.tif"), LAMBERT, report=report)
    assert not any("too small" in w for w in report.warnings)


def test_the_log_states_the_work_up_front_and_its_time_after_the_first_tile(san_gabriel, out_dir):
    report = Recorder()
    shade_dem(san_gabriel, str(out_dir / "out.tif"), LAMBERT, ShadeOptions(tile_size=256), report)
    plan = next(i for i, line in enumerate(report.infos) if line.startswith("Shading 769,671 cells:"))
    estimate = next(i for i, line in enumerate(report.infos) if line.startswith("The first tile took"))
    assert plan < estimate and "tiles on this computer" in report.infos[estimate]


def processing_name(field):
    return field.upper()


@pytest.mark.parametrize("case", ODD_INPUTS)
def test_odd_input_gets_one_sentence(case, tmp_path, out_dir):
    source, options = odd_input(case, tmp_path)
    output = out_dir / "out.tif"
    with pytest.raises(ShadingError) as refused:
        shade_dem(source, str(output), LAMBERT, ShadeOptions(**options))
    assert str(refused.value) == sentence(case, source, processing_name) and not output.exists()


@pytest.mark.parametrize("options", [{"cell_size": 9645}, {"map_scale": 96450000}], ids=["cell_size", "map_scale"])
def test_the_smallest_shading_named_is_made(san_gabriel, out_dir, options):
    shade_dem(san_gabriel, str(out_dir / "out.tif"), LAMBERT, ShadeOptions(**options))
    assert read(out_dir / "out.tif")[0].shape == (2, 4)


@pytest.mark.parametrize("case", ODD_INPUTS)
def test_odd_input_gets_one_sentence_in_qgis(provider, case, tmp_path, out_dir):
    source, options = odd_input(case, tmp_path)
    parameters = {processing_name(field): value for field, value in options.items()}
    with pytest.raises(QgsProcessingException) as refused:
        run({"INPUT": source, "MODEL_FILE": LAMBERT, **parameters, "OUTPUT": str(out_dir / "out.tif")})
    assert str(refused.value) == sentence(case, source, processing_name)


@pytest.mark.parametrize("case", ["one row", "cells of 100 km", "map of 1:1e9", "cut short"])
def test_odd_input_gets_one_sentence_from_qgis_process(installed, case, tmp_path, out_dir):
    source, options = odd_input(case, tmp_path)
    parameters = {processing_name(field): value for field, value in options.items()}
    done, _ = shade_from_the_shell({"INPUT": source, "MODEL_FILE": LAMBERT, **parameters,
                                    "OUTPUT": str(out_dir / "out.tif")}, *installed, check=False)
    said = done.stdout + done.stderr
    # (QGIS's own loading of the layer may print GDAL's lines about a damaged file before it)
    assert done.returncode != 0 and sentence(case, source, processing_name) in said and "Traceback" not in said


class CutsTheDemShort(Report):
    """Cuts the tiled DEM at `path` short once the run is planned, as a share that goes away would."""

    def __init__(self, path):
        self.path, self.end = path, end_of_tiles(path)

    def info(self, message):
        if message.startswith("Shading "):
            os.truncate(self.path, self.end)


@pytest.mark.parametrize("cell_size", [None, 45.0], ids=["its own cells", "resampled"])
def test_a_dem_that_goes_away_during_the_run_gets_one_sentence(tmp_path, out_dir, cell_size):
    """Planned on the whole DEM, then cut short: the shading's reads (of a resampled DEM: its VRT's) fail."""
    source = tiled_copy(dem("san_gabriel_mountains_30m"), tmp_path / "dem.tif")
    with pytest.raises(ShadingError) as refused:
        shade_dem(source, str(out_dir / "out.tif"), LAMBERT, ShadeOptions(cell_size=cell_size), CutsTheDemShort(source))
    assert str(refused.value) == MID_RUN.format(dem=source)


def test_a_dem_that_goes_away_during_the_run_gets_one_sentence_in_qgis(provider, tmp_path, out_dir):
    source = tiled_copy(dem("san_gabriel_mountains_30m"), tmp_path / "dem.tif")
    cut = CutsTheDemShort(source)

    class Feedback(QgsProcessingFeedback):
        def pushInfo(self, message):  # noqa: N802 (QGIS's name)
            cut.info(message)

    with pytest.raises(QgsProcessingException) as refused:
        run({"INPUT": source, "MODEL_FILE": LAMBERT, "OUTPUT": str(out_dir / "out.tif")}, Feedback())
    assert str(refused.value) == MID_RUN.format(dem=source)


def test_a_damaged_dem_names_the_first_cells_it_cannot_read(tmp_path, out_dir):
    """Cut after its first row of tiles (5 of 256 x 256 cells across): the cells from row 256 on are gone."""
    source = cut_short(tiled_copy(dem("san_gabriel_mountains_30m"), tmp_path / "cut.tif"), kept=5)
    fails(source, out_dir, "cannot be read from row 256, column 0 on: the file is damaged or incomplete")
