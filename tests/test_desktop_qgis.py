"""The real desktop QGIS under Xvfb (tests/gui/run_desktop_qgis.py): the packaged plugin, enabled in
a fresh profile, builds its Processing dialog, shades a DEM with the dialog's defaults and the
result lies above the DEM in the project, grey in Multiply blend mode; and in a QGIS whose Python
has no onnxruntime, the plugin's offer, answered Install, installs it into the profile and the
algorithm runs in the same session."""
import os
import shutil

import numpy as np
import pytest
from osgeo import gdal

from gui.run_desktop_qgis import ZIP, run_desktop_qgis
from system_python import pip_reaches_the_registry

gdal.UseExceptions()

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(shutil.which("xvfb-run") is None,
                                 reason="xvfb-run is not installed (make setup installs xvfb and xauth)")]
PARAMETERS = {"INPUT", "BAND", "Z_FACTOR", "MODEL", "MODEL_FILE", "AZIMUTH", "K_MIN", "K_MAX", "Z_MIN", "Z_MAX", "CELL_SIZE",
              "MAP_SCALE", "AERIAL_PERSPECTIVE", "CONTRAST", "BRIGHTNESS", "FLAT_DETAIL", "WATER", "WATER_NODATA",
              "EXTENT", "BLEND", "TILE_SIZE", "PRECISION", "DEVICE", "OUTPUT"}


def desktop_run(folder, offer=False):
    """run_desktop_qgis's report, once QGIS has quit cleanly and the driver saw no failure."""
    assert os.path.exists(ZIP), "make package writes the zip (make test runs it first)"
    done, report = run_desktop_qgis(str(folder), offer=offer)
    assert report is not None, f"QGIS ended without a report (exit {done.returncode}):\n{done.stdout}{done.stderr}"
    assert "error" not in report, report["error"]
    assert done.returncode == 0, done.stdout + done.stderr
    return report


def picture(path):
    """The screenshot as rows x columns x RGB."""
    return np.moveaxis(gdal.Open(path).ReadAsArray()[:3], 0, -1)


def check_dialog_and_shading(report, folder):
    assert report["dialog"]["title"] == "Neural hillshade"
    assert set(report["dialog"]["parameters"]) == PARAMETERS
    assert {"Elevation layer", "Azimuth of the light [optional]"} <= set(report["dialog"]["labels"])
    shading = report["shading"]
    assert shading["valid"] and shading["above_dem"] and shading["multiply"], shading
    assert shading["cells"] == shading["dem_cells"] and shading["range"][0] >= 1 and shading["range"][1] > 200
    assert report["layers"] == [shading["name"], "DEM"]
    dialog, window = picture(str(folder / "dialog.png")), picture(str(folder / "canvas.png"))
    assert dialog.shape[0] > 300 and dialog.shape[1] > 400 and dialog.std() > 20
    assert window.shape[:2] == (900, 1400)
    canvas = window[300:700, 600:1000].astype(float)   # the middle of the map: the tinted, shaded volcano
    assert canvas.std() > 10 and np.ptp(canvas.mean(axis=2)) > 60


def test_the_dialog_is_built_and_the_shading_is_loaded_above_the_dem(tmp_path):
    check_dialog_and_shading(desktop_run(tmp_path), tmp_path)


def test_without_onnxruntime_the_offer_installs_it_and_the_algorithm_runs_without_restart(tmp_path):
    pip_reaches_the_registry(tmp_path)
    report = desktop_run(tmp_path, offer=True)
    offer = report["offer"]
    assert "onnxruntime" in offer["text"] and {"Install", "Not now"} <= set(offer["buttons"])
    folder = os.path.join(report["onnxruntime"]["profile"], "python", "dependencies", "neural_hillshade")
    assert os.path.normpath(folder) in offer["informative"] and f"numpy {np.__version__}" in offer["informative"]
    assert f'--target "{os.path.normpath(folder)}" onnxruntime numpy=={np.__version__}' in offer["details"]
    assert any("is installed in your QGIS profile" in message for message in report["installed"])
    assert report["onnxruntime"]["file"].startswith(os.path.normpath(folder) + os.sep)
    check_dialog_and_shading(report, tmp_path)
