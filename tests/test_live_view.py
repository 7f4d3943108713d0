"""The dock "Neural hillshade view" in the real desktop QGIS under Xvfb (tests/gui/run_live_view.py drives
it with live_view_driver.py, once for this module): it shades what the canvas shows of the San Gabriel
Mountains (1197 x 643 cells of 30 m), above the DEM, grey in Multiply; it follows pans and zooms on
the canvas's cells (never finer than the DEM's); a control changes its pixels; a view is the
algorithm's output with the view's EXTENT and CELL_SIZE, cell for cell; a view cancelled mid-run by a
newer one (held there by the task's test hook, whatever the machine's speed) never draws; a bad value
is told in plain words."""
import os
import shutil

import numpy as np
import pytest
from osgeo import gdal

from gui.run_desktop_qgis import ZIP
from gui.run_live_view import run_live_view

gdal.UseExceptions()

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(shutil.which("xvfb-run") is None,
                                 reason="xvfb-run is not installed (make setup installs xvfb and xauth)")]
DEM_CELL = 30.0
LAYERS = ["Neural hillshade view", "DEM"]   # top first


@pytest.fixture(scope="module")
def seen(tmp_path_factory):
    assert os.path.exists(ZIP), "make package writes the zip (make test runs it first)"
    folder = tmp_path_factory.mktemp("live_view")
    done, report = run_live_view(str(folder))
    assert report is not None, f"QGIS ended without a report (exit {done.returncode}):\n{done.stdout}{done.stderr}"
    assert "error" not in report, report["error"]
    assert done.returncode == 0, done.stdout + done.stderr
    return report


def pixels(path):
    dataset = gdal.Open(path)
    return dataset.GetRasterBand(1).ReadAsArray(), dataset.GetGeoTransform()


def clipped(canvas, dem):
    return [max(canvas[0], dem[0]), max(canvas[1], dem[1]), min(canvas[2], dem[2]), min(canvas[3], dem[3])]


def check_follows_the_canvas(view, layers=LAYERS):
    """The view is the canvas's extent clipped to the DEM, on the canvas's cells or the DEM's, and its
    layer covers those cells of the shading grid."""
    assert view["layers"] == layers and view["above_dem"] and view["multiply"]
    assert view["renderer"] == "singlebandgray" and view["band"] == [1]
    assert view["extent"] == pytest.approx(clipped(view["canvas_extent"], view["dem_extent"]))
    assert view["cell_size"] == pytest.approx(max(view["map_units_per_pixel"], DEM_CELL))
    layer, extent, cell = view["layer_extent"], view["extent"], view["cell_size"]
    # the cells that meet the extent: the layer reaches at most one cell beyond it on each side
    assert layer[0] <= extent[0] + 1e-6 and layer[2] >= extent[2] - 1e-6
    assert layer[0] > extent[0] - cell and layer[2] < extent[2] + cell
    assert (layer[2] - layer[0]) / view["cells"][0] == pytest.approx(cell, rel=0.01)
    shading, _ = pixels(view["file"])
    assert shading.shape == tuple(reversed(view["cells"]))
    assert shading.min() >= 1 and shading.std() > 10   # a real shading of mountains, no data nowhere


def test_the_dock_opens_from_its_button_and_shades_the_dem_the_canvas_shows(seen):
    assert seen.get("deprecations", []) == []   # nothing the plugin called is deprecated in this QGIS
    assert "Neural hillshade view" in seen["toolbar"]
    assert seen["dock"] == {"visible": True, "title": "Neural hillshade view"}
    first = seen["first"]
    # the whole DEM on a canvas larger than it: clipped to the DEM, on the canvas's coarser cells
    assert first["extent"] == pytest.approx(first["dem_extent"])
    assert first["map_units_per_pixel"] > DEM_CELL
    assert first["cells"] == [round(1197 * DEM_CELL / first["cell_size"]), round(643 * DEM_CELL / first["cell_size"])]
    check_follows_the_canvas(first)
    assert first["status"].startswith(f"View of {first['cells'][0]} x {first['cells'][1]} cells of")


def test_after_a_pan_and_a_zoom_the_view_follows_the_canvas(seen):
    first, pan, zoom = seen["first"], seen["pan"], seen["zoom"]
    check_follows_the_canvas(pan)
    assert pan["extent"][0] > first["extent"][0] + 1000   # panned east, past the DEM's west edge
    assert pan["cell_size"] == first["cell_size"]
    check_follows_the_canvas(zoom)
    assert zoom["map_units_per_pixel"] < DEM_CELL and zoom["cell_size"] == DEM_CELL   # never finer than the DEM
    width = [view["canvas_extent"][2] - view["canvas_extent"][0] for view in (pan, zoom)]
    assert width[1] == pytest.approx(width[0] / 2)   # zoomed in by 2


def test_a_control_change_changes_the_pixels(seen):
    before, transform = pixels(seen["zoom"]["file"])
    after, same_transform = pixels(seen["contrast"]["file"])
    assert seen["contrast"]["extent"] == seen["zoom"]["extent"] and transform == same_transform
    assert np.abs(after.astype(int) - before).mean() > 5
    assert after.std() > 1.3 * before.std()   # CONTRAST 2 spreads the tones


def test_a_view_is_the_algorithms_output_with_the_views_extent_and_cell_size(seen):
    view, transform = pixels(seen["contrast"]["file"])
    assert f"The view is saved as {seen['saved_file']}." in seen["saved"]   # the message bar
    for other in (seen["algorithm"], seen["saved_file"]):
        shading, other_transform = pixels(other)
        assert other_transform == transform
        np.testing.assert_array_equal(shading, view)
    parameters = seen["parameters"]
    x_min, y_min, x_max, y_max = seen["contrast"]["extent"]
    assert parameters["EXTENT"] == f"{x_min!r},{x_max!r},{y_min!r},{y_max!r} [EPSG:32611]"
    assert parameters["CELL_SIZE"] == seen["contrast"]["cell_size"] and parameters["CONTRAST"] == 2.0
    assert parameters["MODEL"] == "neural_swisstopo_smr100" and parameters["AZIMUTH"] == 315.0


def test_open_in_the_algorithm_carries_the_view_over(seen):
    dialog, parameters = seen["dialog"], seen["parameters"]
    assert seen["dialog_input"]
    assert {name: dialog[name] for name in parameters if name != "EXTENT"} == \
        {name: value for name, value in parameters.items() if name != "EXTENT"}
    # the dialog writes the extent with QGIS's digits: the same cells
    shown = [float(part) for part in dialog["EXTENT"].split(" [")[0].split(",")]
    carried = [float(part) for part in parameters["EXTENT"].split(" [")[0].split(",")]
    assert shown == pytest.approx(carried, abs=1e-3) and dialog["EXTENT"].endswith("[EPSG:32611]")


def test_a_view_cancelled_by_a_newer_one_never_draws(seen):
    cancel = seen["cancel"]
    older, newer, drawn = cancel["older"], cancel["newer"], cancel["drawn"]
    # the newer view came while the older was mid-run: a tile shaded, its file begun (partial) but not written
    assert cancel["held"] and len(cancel["older_files_while_held"]) == 1
    assert cancel["older_files_while_held"] != [os.path.basename(older["path"])]
    assert newer["number"] == older["number"] + 1
    assert older["outcome"] == "cancelled" and older["ended"] == "cancelled"   # the core stopped
    assert older["path"] not in drawn and cancel["older_files_left"] == []   # nor a partial file
    assert newer["outcome"] == "shaded" and drawn[-1] == newer["path"]


def test_a_bad_value_is_told_in_plain_words(seen):
    bad = seen["bad_value"]
    assert bad["outcome"] == "failed"
    assert bad["status"] == "K_MIN and K_MAX must lie between 0 and 1, not 2.0."


def test_only_the_view_on_the_map_keeps_a_file(seen):
    views = seen["views"]
    shown = [view for view in views if view["outcome"] == "shaded"][-1]
    assert seen["files_in_session_folder"] == [os.path.basename(shown["path"])]
    assert {view["outcome"] for view in views} == {"shaded", "cancelled", "failed"}


def test_the_pictures_show_the_shaded_map_beside_the_dock(seen):
    plain, changed = (np.moveaxis(gdal.Open(path).ReadAsArray()[:3], 0, -1).astype(float)
                      for path in seen["screenshots"])
    assert plain.shape == changed.shape == (900, 1400, 3)
    middle = (slice(250, 650), slice(400, 900))   # the map, left of the dock
    assert plain[middle].std() > 20 and np.abs(changed[middle] - plain[middle]).mean() > 1


def test_a_lake_chosen_as_water_shades_as_one_even_tone(seen):
    water = seen["water"]
    check_follows_the_canvas(water, ["Neural hillshade view", "Lake", "DEM"])   # QGIS put the lake above the DEM
    assert water["carried"]   # Open in the algorithm takes the same layer as WATER
    shading, (x0, cell, _, y0, _, _) = pixels(water["file"])
    x_min, y_min, x_max, y_max = water["lake"]
    inside = shading[int((y0 - y_max) / cell) + 3:int((y0 - y_min) / cell) - 3,
                     int((x_min - x0) / cell) + 3:int((x_max - x0) / cell) - 3]
    assert inside.size > 80 * 80 and np.ptp(inside) <= 1   # the lake: one tone, no ripples of the DEM
    without, _ = pixels(seen["contrast"]["file"])
    assert without[int((y0 - y_max) / cell) + 3:int((y0 - y_min) / cell) - 3,
                   int((x_min - x0) / cell) + 3:int((x_max - x0) / cell) - 3].std() > 10   # mountains there before


def test_unloading_takes_the_dock_its_layer_and_its_files_away(seen):
    assert seen["unloaded"] == {"layer_left": False, "folder_left": False,
                                "toolbar": [name for name in seen["toolbar"] if name != "Neural hillshade view"]}
