"""The algorithm inside QGIS: processing.run, batch, a graphical model, styling, cancel, errors."""
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from osgeo import gdal
from qgis.core import (QgsApplication, QgsProcessingContext, QgsProcessingException, QgsProcessingFeedback,
                       QgsProcessingModelAlgorithm, QgsProject, QgsRasterLayer)
from qgis.PyQt.QtGui import QPainter

from processing_run import model_output, run
from rasters import crop_dem, dem, read, write_dem
from recorder import Recorder
from relief_shading_plugin.core import PARAMETERS, ShadeOptions, shade_dem
from relief_shading_plugin.core.model import shipped_models
from relief_shading_plugin.shade_algorithm import ShadeAlgorithm

gdal.UseExceptions()

HERE = os.path.dirname(os.path.abspath(__file__))
NAMES = ["INPUT", "BAND", "Z_FACTOR", "MODEL", "MODEL_FILE", "AZIMUTH", "K_MIN", "K_MAX", "Z_MIN", "Z_MAX", "CELL_SIZE",
         "MAP_SCALE", "AERIAL_PERSPECTIVE", "CONTRAST", "BRIGHTNESS", "FLAT_DETAIL", "WATER", "WATER_NODATA", "EXTENT",
         "BLEND", "TILE_SIZE", "PRECISION", "DEVICE", "OUTPUT"]


def test_algorithm_is_registered_with_help(provider):
    algorithm = QgsApplication.processingRegistry().algorithmById("neuralhillshade:shade")
    assert algorithm.displayName() == "Neural hillshade" and provider.name() == "Neural Hillshade"
    assert [p.name() for p in algorithm.parameterDefinitions()] == NAMES
    assert "analytic_lambert" in algorithm.parameterDefinition("MODEL").options()
    assert "chosen from the terrain" in algorithm.shortHelpString() and "Coarser cells" in algorithm.shortHelpString()
    for parameter in algorithm.parameterDefinitions():   # the tooltip of each label explains it
        assert len(parameter.help()) > 20 and parameter.help() in algorithm.shortHelpString()


def test_help_has_no_line_break_inside_a_paragraph():
    """QGIS's help panel makes a paragraph of every line: a line break inside a sentence would cut it."""
    blocks = re.findall(r"<(p|dd)>(.*?)</\1>", ShadeAlgorithm().shortHelpString(), re.S)
    assert len(blocks) == len(NAMES) + 2
    assert [text for _, text in blocks if "\n" in text] == []


def test_every_parameter(provider, san_gabriel, tmp_path, models):
    output = str(tmp_path / "shading.tif")
    result = run({"INPUT": san_gabriel, "BAND": 1, "MODEL": "analytic_lambert", "MODEL_FILE": models["lambert"],
                  "AZIMUTH": 135, "K_MIN": 0.1, "K_MAX": 0.6, "Z_MIN": 0, "Z_MAX": 3000, "CELL_SIZE": 60,
                  "BLEND": 10, "TILE_SIZE": 256, "PRECISION": "float", "OUTPUT": output})
    assert result["OUTPUT"] == output
    shading, dataset = read(output)
    assert (dataset.RasterXSize, dataset.RasterYSize) == (598, 322)   # 60 m cells over the same extent
    metadata = dataset.GetMetadata()
    assert metadata["NEURAL_HILLSHADE_AZIMUTH"] == "135"
    assert metadata["NEURAL_HILLSHADE_K_RANGE"] == "0.1 0.6"
    assert metadata["NEURAL_HILLSHADE_Z_RANGE"] == "0 3000"
    assert shading.min() >= 1 and shading.std() > 5


def test_defaults_come_from_the_model(provider, san_gabriel, tmp_path):
    """Unset optional values, as absent keys or as the NULL a graphical model passes, take the defaults."""
    from qgis.core import NULL
    absent, null = str(tmp_path / "absent.tif"), str(tmp_path / "null.tif")
    run({"INPUT": san_gabriel, "OUTPUT": absent})
    run({"INPUT": san_gabriel, "AZIMUTH": NULL, "K_MIN": NULL, "K_MAX": NULL, "OUTPUT": null})
    metadata = [gdal.Open(path).GetMetadata() for path in (absent, null)]
    assert metadata[0]["NEURAL_HILLSHADE_AZIMUTH"] == metadata[1]["NEURAL_HILLSHADE_AZIMUTH"] == "315"   # the model's
    assert metadata[0]["NEURAL_HILLSHADE_K_RANGE"] == metadata[1]["NEURAL_HILLSHADE_K_RANGE"]


def test_batch_of_two_dems(provider, tmp_path):
    """As Batch Processing does: one run per row, each with its own context and feedback."""
    rows = [(dem("mount_st_helens_volcano_30m"), tmp_path / "volcano.tif"),
            (dem("dallas_flat_lowland_3arcsec"), tmp_path / "dallas.tif")]
    for source, output in rows:
        run({"INPUT": source, "K_MAX": 0.5, "OUTPUT": str(output)})
    for source, output in rows:   # each row as the core shades that DEM alone: nothing carried over
        alone = str(output.with_name("alone.tif"))
        shade_dem(source, alone, shipped_models()["neural_swisstopo_smr100"], ShadeOptions(k_max=0.5))
        assert np.array_equal(read(output)[0], read(alone)[0])
        assert gdal.Open(str(output)).GetSpatialRef().IsSame(gdal.Open(source).GetSpatialRef())


def test_graphical_model_chains_the_algorithm(provider, san_gabriel, tmp_path):
    import processing
    model = QgsProcessingModelAlgorithm()
    assert model.fromFile(os.path.join(HERE, "data", "neural_hillshade_statistics.model3"))
    shading, statistics = str(tmp_path / "shading.tif"), str(tmp_path / "statistics.html")
    output = model_output(model, "shading")
    results = processing.run(model, {"dem": san_gabriel, output: shading,
                                     model_output(model, "statistics"): statistics})
    assert results[output] == shading and os.path.exists(statistics)
    assert gdal.Open(shading).GetMetadataItem("NEURAL_HILLSHADE_AZIMUTH") == "135"
    assert "Mean" in open(statistics).read()


def test_result_opens_as_grey_shading_to_multiply_with_holes_transparent(provider, san_gabriel, tmp_path,
                                                                        monkeypatch):
    import processing
    from processing.gui import Postprocessing
    # QGIS's path without a main window (from 3.40 on it asks qgis.utils.iface; 3.22 never does):
    # pytest-qgis's stand-in iface answers layerTreeView() with a MagicMock, which QGIS 3.44 hands to
    # C++ (tests/test_desktop_qgis.py loads the result in the real desktop)
    monkeypatch.setattr(Postprocessing, "iface", None, raising=False)
    elevation, _ = read(crop_dem(san_gabriel, tmp_path / "crop.tif", 300, 100, 200, 160))
    elevation[40:80, 50:120] = -9999   # a hole in the DEM
    source = write_dem(tmp_path / "holed.tif", elevation, nodata=-9999)
    output = str(tmp_path / "shading.tif")
    context = QgsProcessingContext()
    context.setProject(QgsProject.instance())
    processing.runAndLoadResults("neuralhillshade:shade", {"INPUT": source, "OUTPUT": output}, context=context)
    layer = next(layer for layer in QgsProject.instance().mapLayers().values()
                 if isinstance(layer, QgsRasterLayer) and layer.source() == output)
    assert layer.renderer().type() == "singlebandgray"
    assert layer.renderer().contrastEnhancement().minimumValue() == 1
    assert layer.blendMode() == QPainter.CompositionMode.CompositionMode_Multiply
    # what the map draws: grey, opaque where there is terrain, transparent in the hole (nodata 0)
    block = layer.renderer().block(1, layer.extent(), 200, 160)
    pixels = np.array([[block.color(row, col) for col in range(200)] for row in range(160)], np.uint32)
    alpha, red, green, blue = ((pixels >> shift) & 255 for shift in (24, 16, 8, 0))
    hole = elevation == -9999
    assert (alpha[hole] == 0).all() and (alpha[~hole] == 255).all()
    assert (red == green).all() and (green == blue).all() and red[~hole].std() > 5
    QgsProject.instance().removeMapLayer(layer.id())


def test_progress_and_cancel(provider, san_gabriel, tmp_path):
    feedback = QgsProcessingFeedback()
    seen = []
    feedback.progressChanged.connect(lambda value: (seen.append(value), feedback.cancel()))
    output = tmp_path / "shading.tif"
    with pytest.raises(QgsProcessingException, match="Cancelled: no output was written"):
        run({"INPUT": san_gabriel, "TILE_SIZE": 256, "OUTPUT": str(output)}, feedback)
    assert seen and seen[0] < 100 and os.listdir(tmp_path) == []


def test_errors_reach_the_user(provider, san_gabriel, tmp_path):
    with pytest.raises(QgsProcessingException, match=r"K_MIN \(0.9\) must be smaller than K_MAX \(0.1\)"):
        run({"INPUT": san_gabriel, "K_MIN": 0.9, "K_MAX": 0.1, "OUTPUT": str(tmp_path / "out.tif")})
    assert os.listdir(tmp_path) == []


def test_output_set_to_the_input_dem_is_refused(provider, san_gabriel, tmp_path):
    dem_path = tmp_path / "dem.tif"
    dem_path.write_bytes(open(san_gabriel, "rb").read())
    before = dem_path.read_bytes()
    with pytest.raises(QgsProcessingException, match="is the input DEM .*would destroy it"):
        run({"INPUT": str(dem_path), "OUTPUT": str(dem_path)})
    assert dem_path.read_bytes() == before and os.listdir(tmp_path) == ["dem.tif"]


def test_log_names_model_ranges_cells_and_time(provider, san_gabriel, tmp_path):
    recorder = Recorder()
    run({"INPUT": san_gabriel, "OUTPUT": str(tmp_path / "out.tif")}, recorder.feedback())
    log = "\n".join(recorder.infos)
    for expected in ("Model: neural_swisstopo_smr100", "trained for light from 315 degrees on 10 m cells",
                     "Elevations 315 to 2295", "cells of 30 m", "Shaded", " s;"):
        assert expected in log
    assert isinstance(ShadeAlgorithm().createInstance(), ShadeAlgorithm)


@pytest.fixture(scope="module")
def toolbox_dialog(san_gabriel, tmp_path_factory):
    """QGIS's own Toolbox dialog, offscreen in its own process: what it prints (tests/gui/toolbox_dialog.py),
    by the line's first word, and the shading it ran."""
    output = tmp_path_factory.mktemp("dialog") / "dialog.tif"
    done = subprocess.run([sys.executable, os.path.join(HERE, "gui", "toolbox_dialog.py"), san_gabriel, str(output)],
                          capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, QT_QPA_PLATFORM="offscreen"))
    assert done.returncode == 0, done.stderr[-2000:]
    lines = (line.partition(": ") for line in done.stdout.splitlines())
    return {key: value for key, _, value in lines if key in ("widgets", "help", "dialog", "output")}, output


def test_toolbox_dialog_hands_over_parameters_that_run(toolbox_dialog):
    printed, output = toolbox_dialog
    assert printed["dialog"].startswith("Neural hillshade") and "'PRECISION'" in printed["dialog"]
    assert gdal.Open(str(output)).GetMetadataItem("NEURAL_HILLSHADE_AZIMUTH") == "135"


def test_toolbox_dialog_has_short_labels_and_shows_real_defaults(toolbox_dialog):
    shown = json.loads(toolbox_dialog[0]["widgets"])   # name: [label, spin box text]
    assert list(shown) == NAMES
    assert {name: label for name, (label, _) in shown.items() if len(label) > 50} == {}
    assert shown["AZIMUTH"][1] == "315.0" and shown["BLEND"][1] == "20"
    # chosen from the DEM when empty: no invented number
    assert shown["K_MIN"][1] == shown["K_MAX"][1] == shown["CELL_SIZE"][1] == "Not set"
    assert shown["K_MIN"][0] == "Lowest relative elevation K min (0-1) [optional]"


def test_toolbox_dialog_shows_the_neutral_values_of_the_controls(toolbox_dialog):
    """Where a control has a value that leaves the shading as the network draws it, the dialog shows
    it; "Not set" stays where the run chooses the value from the DEM."""
    shown = json.loads(toolbox_dialog[0]["widgets"])
    assert {name: shown[name][1] for name in ("AERIAL_PERSPECTIVE", "CONTRAST", "BRIGHTNESS", "FLAT_DETAIL")} == \
        {"AERIAL_PERSPECTIVE": "0.00", "CONTRAST": "1.00", "BRIGHTNESS": "0.00", "FLAT_DETAIL": "0.00"}
    assert {shown[name][1] for name in ("K_MIN", "K_MAX", "Z_MIN", "Z_MAX", "CELL_SIZE", "MAP_SCALE")} == {"Not set"}


def test_toolbox_help_panel_shows_each_explanation_as_one_paragraph(toolbox_dialog):
    lines = json.loads(toolbox_dialog[0]["help"]).splitlines()
    assert lines[0] == "Neural hillshade" and lines[1].startswith("Draws a relief shading") and lines[1].endswith(".")
    assert [p.processing_name for p in PARAMETERS if p.processing and p.help not in lines] == []


def test_a_model_from_make_train_smoke_shades_through_processing(provider, san_gabriel, tmp_path):
    """What a cartographer gets from training on their own pair runs in the Toolbox as MODEL_FILE."""
    pytest.importorskip("torch")
    if not os.path.isdir(os.path.join(HERE, "..", "..", "shared", "data", "interlaken")):
        pytest.skip("../shared/data/interlaken is absent")
    # its own process, as `make train-smoke`: torch's threads and QGIS's exit do not mix
    subprocess.run([sys.executable, "-m", "training.train", "--smoke", "--out", str(tmp_path / "smoke")],
                   cwd=os.path.dirname(HERE), check=True, capture_output=True)
    output = str(tmp_path / "shading.tif")
    run({"INPUT": san_gabriel, "MODEL_FILE": str(tmp_path / "smoke" / "smoke_test.onnx"), "OUTPUT": output})
    shading, dataset = read(output)
    assert dataset.GetMetadata()["NEURAL_HILLSHADE_MODEL"] == "smoke_test"
    assert shading.min() >= 1 and shading.std() > 1
