"""The faster paths shade as the plain ones of commit BASE do, within one grey level: the networks' rewritten
graphs (models/optimise_graph.py), tiles shaded side by side on one-thread sessions and the tone
controls in float32, against the tree and the exported networks of commit BASE, on every real DEM:
no cell moves by more than a level, and nearly all stay as they were."""
import json
import os
import subprocess
import sys
import tarfile

import numpy as np
import onnx
import pytest
from osgeo import gdal

from rasters import DEMS, ROOT, read

gdal.UseExceptions()

BASE = "8a07b59"   # the tree without the faster paths (tiles in whole poolings), its graphs as exported
CROP = 1000        # cells a side: several large tiles, shaded side by side
SHADE = os.path.join(ROOT, "tests", "identity_shade.py")
NETWORKS = ("neural_swisstopo_smr100", "neural_swisstopo_smr100_25m")
CONTROLS = {"aerial_perspective": 0.4, "contrast": 1.3, "brightness": 0.2, "flat_detail": 0.5}


@pytest.fixture(scope="module")
def base_tree(tmp_path_factory):
    """The code and the models of BASE, unpacked from git."""
    folder = tmp_path_factory.mktemp("base")
    archive = folder / "tree.tar"
    try:
        with open(archive, "wb") as out:
            subprocess.run(["git", "archive", BASE, "relief_shading_plugin", "models", "metadata.txt"], cwd=ROOT,
                           stdout=out, stderr=subprocess.PIPE, check=True)
    except (OSError, subprocess.CalledProcessError) as error:
        pytest.skip(f"commit {BASE} is not in this clone ({error}): fetch the full history to compare")
    with tarfile.open(archive) as files:
        files.extractall(folder / "tree", **({"filter": "data"} if hasattr(tarfile, "data_filter") else {}))
    return str(folder / "tree")


def _shade(tree, jobs, folder):
    jobs_file = os.path.join(folder, "jobs.json")
    json.dump(jobs, open(jobs_file, "w"))
    done = subprocess.run([sys.executable, SHADE, tree, jobs_file], capture_output=True, text=True,
                          env=dict(os.environ, PYTHONPATH=tree, GDAL_PAM_ENABLED="NO"), timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]


def test_the_shipped_networks_are_the_rewritten_graphs_with_the_exported_metadata(base_tree):
    for name in NETWORKS:
        exported, shipped = (onnx.load(os.path.join(tree, "models", name + ".onnx")) for tree in (base_tree, ROOT))
        metadata = {p.key: p.value for p in shipped.metadata_props}
        assert metadata.pop("graph").startswith("optimised by models/optimise_graph.py")
        assert metadata == {p.key: p.value for p in exported.metadata_props}
        ops = [node.op_type for node in shipped.graph.node]
        assert "Pow" not in ops and "Sqrt" in ops
        convolutions = [[(a.name, onnx.helper.get_attribute_value(a)) for a in node.attribute if a.name != "dilations"]
                        for node in shipped.graph.node if node.op_type == "Conv"]
        assert not any(("kernel_shape", [1, 49]) in c for c in convolutions), "no 49-tap row over the whole tile"
        assert any(("group", 8) in c and ("kernel_shape", [49, 1]) in c for c in convolutions), "the polyphase blur"


@pytest.mark.parametrize("network", NETWORKS)
def test_the_faster_paths_shade_every_dem_within_one_grey_level(base_tree, tmp_path, network):
    jobs = {"before": [], "after": []}
    for dem in sorted(f for f in os.listdir(DEMS) if f.endswith(".tif")):
        source = gdal.Open(os.path.join(DEMS, dem))
        width, height = min(CROP, source.RasterXSize), min(CROP, source.RasterYSize)
        crop = gdal.Translate(str(tmp_path / dem), source, srcWin=[(source.RasterXSize - width) // 2,
                              (source.RasterYSize - height) // 2, width, height]).GetDescription()
        for label, options in (("defaults", {}), ("controls", CONTROLS)):
            for tree in jobs:
                jobs[tree].append({"dem": crop, "output": str(tmp_path / f"{tree}-{label}-{dem}"), "options": options,
                                   "model": os.path.join(base_tree if tree == "before" else ROOT, "models",
                                                         network + ".onnx")})
    for tree, folder in (("before", base_tree), ("after", ROOT)):
        _shade(folder, jobs[tree], str(tmp_path))
    identical = []
    for before, after in zip(jobs["before"], jobs["after"]):
        old, new = (read(job["output"])[0].astype(int) for job in (before, after))
        difference = np.abs(new - old)
        assert difference.max() <= 1, (after["output"], difference.max())
        assert np.array_equal(old == 0, new == 0), "the same cells hold data"
        identical.append((os.path.basename(after["output"]), (difference == 0).mean()))
    # a flat sea shades one even grey: where that grey lies within float32's rounding of a level's edge,
    # all its cells move together (1 % of the Kattegat with the controls on the 25 m network)
    shares = [share for _, share in identical]
    assert min(shares) > 0.98 and np.mean(shares) > 0.998, identical
