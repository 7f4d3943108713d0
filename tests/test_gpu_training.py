"""Training on a GPU machine, tried on the CPU: scripts/train_on_gpu.sh with the smoke configuration, from
an arrays file, in a Python that cannot import GDAL (as the GPU machine's), trains and exports; and the
arrays file trains the same model as the GeoTIFFs it was made from."""
import io
import json
import os
import subprocess
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="torch is not installed (its CPU wheel is for Python 3.11 only)")

from relief_shading_plugin.core.errors import ShadingError
from relief_shading_plugin.core.model import load_model
from training.arrays import read_arrays, write_arrays
from training.config import ROOT, Config
from training.train import train

SMOKE = os.path.join(ROOT, "training", "configs", "smoke.json")
# a sitecustomize.py: osgeo cannot be imported, and each try is written down (code may swallow the error)
NO_GDAL = """import os, sys
class NoGDAL:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == "osgeo":
            with open(os.environ["GDAL_TRIES"], "a") as f:
                f.write(name + "\\n")
            raise ImportError(f"No module named {name!r} (GDAL is blocked: a GPU machine may have none)")
sys.meta_path.insert(0, NoGDAL())
"""


@pytest.fixture(scope="module")
def smoke_arrays(tmp_path_factory):
    arrays = tmp_path_factory.mktemp("arrays") / "smoke.npz"
    subprocess.run([sys.executable, "-m", "training.arrays", str(arrays), "--config", SMOKE], cwd=ROOT, check=True)
    return arrays


@pytest.fixture(scope="module")
def gpu_run(tmp_path_factory, smoke_arrays):
    """The folder of the script's run on the CPU without GDAL, from `smoke_arrays`, and what GDAL was asked."""
    tmp, arrays = tmp_path_factory.mktemp("gpu"), smoke_arrays
    (tmp / "no_gdal").mkdir()
    (tmp / "no_gdal" / "sitecustomize.py").write_text(NO_GDAL)
    tries = tmp / "gdal_tries.txt"
    tries.write_text("")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp / "no_gdal"), os.environ.get("PYTHONPATH", "")]),
           "GDAL_TRIES": str(tries), "PYTHON": sys.executable, "DEVICE": "cpu", "STEPS": "6", "ARRAYS": str(arrays)}
    run = subprocess.run([os.path.join(ROOT, "scripts", "train_on_gpu.sh"), str(tmp / "out"), SMOKE], env=env,
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-3000:]
    return tmp / "out", tries.read_text().split()


@pytest.mark.slow
def test_the_gpu_script_trains_and_exports_without_gdal(gpu_run):
    out, gdal_tries = gpu_run
    assert gdal_tries == ["osgeo"]   # the script's own look for GDAL, then nothing
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 6 and summary["device"] == "cpu" and np.isfinite(summary["final"]["mse"])
    assert set(summary["baselines"]) == set(summary["final"]["by_region"])   # gdaldem's, from the file
    assert torch.load(out / "checkpoint.pt", weights_only=False)["step"] == 6
    model = load_model(str(out / "smoke_test.onnx"))
    assert model.info.name == "smoke_test" and model.metadata["training_region"].endswith("(EPSG:2056)")


@pytest.mark.slow
def test_the_arrays_file_trains_the_same_model_as_the_geotiffs(gpu_run, tmp_path):
    out, _ = gpu_run
    from_geotiffs = torch.load(train(Config.load(SMOKE), str(tmp_path), log=io.StringIO()), weights_only=False)
    from_arrays = torch.load(out / "checkpoint.pt", weights_only=False)
    assert from_arrays["history"]["loss"] == from_geotiffs["history"]["loss"]
    assert from_arrays["history"]["validation"] == from_geotiffs["history"]["validation"]
    for name, weights in from_geotiffs["ema_model"].items():
        assert torch.equal(from_arrays["ema_model"][name], weights), name


def same_pair(a, b):
    arrays = lambda pair: [pair.dem, pair.relief, *pair.masks.values()]
    return (all(x.dtype == y.dtype and np.array_equal(x, y, equal_nan=x.dtype.kind == "f")
                for x, y in zip(arrays(a), arrays(b), strict=True)) and list(a.masks) == list(b.masks)
            and (a.geotransform, a.srs_wkt, a.crs, a.z_range) == (b.geotransform, b.srs_wkt, b.crs, b.z_range))


def test_the_arrays_file_gives_back_what_the_geotiffs_give(tmp_path):
    """Two DEM sources, Terrain Tiles' flats unweighted, DHM25 softened at random and both trained and
    validated on, its softened copies validated on too: all as the GeoTIFFs give them."""
    from training.regions import prepared_data   # GDAL
    cfg = Config.load(os.path.join(ROOT, "training", "configs", "soft_gain.json"))
    made = prepared_data(cfg)
    write_arrays(str(tmp_path / "arrays.npz"), cfg, made)
    read = read_arrays(str(tmp_path / "arrays.npz"), cfg)
    assert [(s.flat_weight, s.softening) for s in read.sources] == [(s.flat_weight, s.softening) for s in made.sources]
    assert [s.flat_weight for s in read.sources] == [1.0, 0.0] and read.sources[0].softening is not None
    assert all(same_pair(r.pair, m.pair) for r, m in zip(read.sources, made.sources, strict=True))
    assert list(read.validation) == list(made.validation) and len(read.validation) == 3
    assert all(same_pair(read.validation[name], pair) for name, pair in made.validation.items())
    assert read.validation["yardstick strip, dem_dhm25_25m.tif"] is read.sources[0].pair   # one pair, as made
    for name, shadings in made.hillshades.items():
        assert list(read.hillshades[name]) == list(shadings)
        assert all(np.array_equal(read.hillshades[name][b], s) and s.dtype == np.uint8 for b, s in shadings.items())


def test_an_arrays_file_is_read_only_for_the_settings_it_was_made_for(smoke_arrays):
    with pytest.raises(ShadingError, match=r"other data settings \(holdout, cell_size\)"):
        read_arrays(str(smoke_arrays), Config.load(SMOKE, cell_size=20.0, holdout=1))
    with pytest.raises(ShadingError, match="does not exist; make it where GDAL is installed: python -m training"):
        read_arrays(str(smoke_arrays) + ".missing", Config.load(SMOKE))


@pytest.mark.slow
def test_bf16_autocasts_the_forward_pass(gpu_run, smoke_arrays, tmp_path):
    full = torch.load(gpu_run[0] / "checkpoint.pt", weights_only=False)["history"]["loss"][0]
    checkpoint = train(Config.load(SMOKE, steps=1, validate_every=1), str(tmp_path), log=io.StringIO(),
                       arrays=str(smoke_arrays), bf16=True)
    half, = torch.load(checkpoint, weights_only=False)["history"]["loss"]
    assert half != full and half == pytest.approx(full, rel=0.02)   # the same first batch, in bfloat16's 3 digits


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a CUDA GPU")
def test_cuda_without_a_gpu_ends_in_one_sentence(tmp_path):
    command = [sys.executable, "-m", "training.train", "--smoke", "--device", "cuda", "--out", str(tmp_path)]
    run = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 1 and run.stderr.strip().splitlines()[-1] == (
        f"error: --device cuda needs a CUDA GPU, and torch {torch.__version__} finds none here "
        "(torch.cuda.is_available() is false); train on the CPU with --device cpu.")
