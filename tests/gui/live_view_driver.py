"""Drives the dock "Neural hillshade view" in a real desktop QGIS: started by run_live_view.py as
`qgis --code tests/gui/live_view_driver.py`, with NEURAL_HILLSHADE_LIVE holding its settings as JSON:
{"dem": DEM, "out": FOLDER, "gui": this folder, "mode": "test" | "bench", "views": N}.

"test": the DEM is loaded (tinted), the dock opened with its own button; the first view, a pan, a zoom
and a control change are each waited for and described (the layer's place, blend mode, renderer,
extent and cells beside the canvas's); the view's file is copied at each step, the algorithm is run
with the view's parameters (algorithm.tif), the view is saved (saved.tif), "Open in the algorithm"
is read back, a bad value's message, a view held mid-run (ShadingTask's test hook) and cancelled by a
newer one and a lake chosen as water are watched; the plugin is unloaded at the end. Each step waits
for what it watches, not for a time: the steps hold on a slow or loaded machine.
"test" ends with the README's pictures (live_view.png, live_view_changed.png).
"bench": on a 1000 x 700-pixel canvas, at the DEM's cells, 2.5x and 5x, N pans each of the grey view and
of the colour relief in swiss, alternated: the seconds from setting the canvas's extent to the end of
the canvas's render after the view was drawn.
FOLDER/report.json tells what was seen ("error": the traceback of a failure)."""
import json
import os
import shutil
import statistics
import sys
import time
import warnings

import processing
from qgis.core import QgsPointXY, QgsProject, QgsRectangle
from qgis.PyQt.QtGui import QPainter
from qgis.PyQt.QtCore import QTimer
from qgis.utils import iface, plugins

SETTINGS = json.loads(os.environ["NEURAL_HILLSHADE_LIVE"])
sys.path.insert(0, SETTINGS["gui"])   # QGIS runs this file's text: no __file__ to find its neighbours by
import qgis_script  # noqa: E402
from qgis_script import Gate, tint, wait_for  # noqa: E402

OUT = SETTINGS["out"]
PLUGIN_FOLDER = os.sep + os.path.join("plugins", "neural_hillshade") + os.sep
BENCH_CANVAS = (1000, 700)
BENCH_ZOOMS = (1.0, 2.5, 5.0)
BENCH_COLOURS = ("grey", "swiss")   # the panel's choices, each pan in one: grey, swiss; swiss, grey; ...
report = {}


def note_deprecation(message, category, filename, lineno, file=None, line=None):
    """A deprecated QGIS or Qt call of the plugin's (QGIS 3.40 and later warn at each)."""
    if PLUGIN_FOLDER in filename:
        report.setdefault("deprecations", []).append(f"{filename}:{lineno}: {category.__name__}: {message}")


warnings.simplefilter("always", DeprecationWarning)
warnings.showwarning = note_deprecation


def live_view():
    return plugins["neural_hillshade"].live_view


class Watch:
    """When the view last drew, and when the canvas next finished a render begun after that."""

    def __init__(self, view, canvas):
        self.view = view
        self.drawn_paths, self.drawn_at, self.started_at, self.rendered_at = [], None, None, None
        view.drawn.connect(self.drawn)
        canvas.renderStarting.connect(self.starting)
        canvas.mapCanvasRefreshed.connect(self.refreshed)

    def drawn(self, path):
        self.drawn_paths.append(path)
        self.drawn_at, self.started_at, self.rendered_at = time.perf_counter(), None, None

    def starting(self):
        if self.drawn_at is not None and self.started_at is None:
            self.started_at = time.perf_counter()

    def refreshed(self):
        if self.started_at is not None and self.rendered_at is None:
            self.rendered_at = time.perf_counter()

    def expect(self):
        self.drawn_at, self.started_at, self.rendered_at = None, None, None

    def idle(self):
        """No view shading, and none still to come of a burst of changes (the dock's quiet timer)."""
        return self.view.running is None and not self.view.timer.isActive()

    def until_ended(self, asked, what, seconds=120):
        """Until a view numbered above `asked` (the dock's count before a change) has ended, the dock idle."""
        yield from wait_for(lambda: self.view.count > asked and self.idle()
                            and self.view.views[-1]["outcome"] != "shading", seconds, what)

    def until_rendered(self, what, seconds=120):
        """Until the newest view asked for is drawn and rendered (a view asked for earlier, by the dock's
        own resizing of the canvas say, may draw first)."""
        yield from wait_for(lambda: self.rendered_at is not None and self.idle()
                            and self.drawn_paths[-1:] == [self.view.views[-1]["path"]], seconds, what)


def bounds(rectangle):
    return [rectangle.xMinimum(), rectangle.yMinimum(), rectangle.xMaximum(), rectangle.yMaximum()]


def describe(view, dem, canvas, name):
    """The view layer beside the DEM and the canvas, and a copy of its file (FOLDER/name.tif)."""
    layer, order = view.layer, QgsProject.instance().layerTreeRoot().layerOrder()
    entry = view.views[-1]
    copy = shutil.copy(layer.source(), os.path.join(OUT, name + ".tif"))
    settings = canvas.mapSettings()
    return {"file": copy, "layers": [item.name() for item in order], "above_dem": order.index(layer) < order.index(dem),
            "multiply": layer.blendMode() == QPainter.CompositionMode.CompositionMode_Multiply,
            "renderer": layer.renderer().type(), "band": layer.renderer().usesBands(),
            "layer_extent": bounds(layer.extent()), "cells": [layer.width(), layer.height()],
            "cell_size": entry["cell_size"], "extent": list(entry["extent"]),
            "canvas_extent": bounds(settings.visibleExtent()), "canvas_pixels": [canvas.width(), canvas.height()],
            "map_units_per_pixel": canvas.mapUnitsPerPixel(), "dem_extent": bounds(dem.extent()),
            "status": view.panel.status.text()}


def files_of(view, entry):
    """The files of a view in the session's folder: its own, and the partial one the core writes first."""
    return [name for name in os.listdir(view.folder) if os.path.basename(entry["path"]) in name]


def watch_a_view_cancelled(view, watch):
    """A view held mid-run, then a newer one: the first must stop, never draw and leave no file."""
    from neural_hillshade.live_view_task import ShadingTask   # the plugin's, as QGIS loaded it
    yield from wait_for(watch.idle, 120, "the view to be idle")
    # the core asks whether to stop before and after each tile: at its second question, the older view
    # has shaded a tile and begun its file; held there, it is mid-run however fast the machine
    gate = Gate(at_call=2)
    ShadingTask.test_hook_on_asked_to_stop = gate
    try:
        watch.expect()
        view.refresh()
        older = view.views[-1]
        yield from wait_for(lambda: gate.reached.is_set() or view.running is None, 120, "the older view to be held")
        held = gate.reached.is_set() and view.running is gate.held
        files_while_held = files_of(view, older)
        view.refresh()   # the newer view: cancels the older one, still held in its run
    finally:
        gate.released.set()
        ShadingTask.test_hook_on_asked_to_stop = None
    yield from watch.until_rendered("the newer view")
    newer = view.views[-1]
    report["cancel"] = {"older": older, "newer": newer, "drawn": list(watch.drawn_paths),
                        "held": held and gate.held.number == older["number"],
                        "older_files_while_held": files_while_held, "older_files_left": files_of(view, older)}


def pictures(view, dem, canvas, watch):
    """The README's: the dock beside the map filled with the DEM, then aerial perspective at 1."""
    view.panel.tones["contrast"].clear()
    yield from wait_for(watch.idle, 120, "the view to be idle")
    centre, height = dem.extent().center(), dem.extent().height() * 0.95
    width = height * canvas.width() / canvas.height()
    watch.expect()
    canvas.setExtent(QgsRectangle(centre.x() - width / 2, centre.y() - height / 2, centre.x() + width / 2,
                                  centre.y() + height / 2))
    canvas.refresh()
    yield from watch.until_rendered("the view for the picture")
    yield 0.5
    qgis_script.save(iface.mainWindow(), OUT, "live_view.png", report)
    watch.expect()
    view.panel.tones["aerial_perspective"].setValue(1.0)
    yield from watch.until_rendered("the view with aerial perspective")
    yield 0.5
    qgis_script.save(iface.mainWindow(), OUT, "live_view_changed.png", report)


def lake(extent):
    """A square lake of 3 km in the middle of `extent`, a GeoJSON file in the DEM's CRS (UTM 11N)."""
    x, y = (extent[0] + extent[2]) / 2, (extent[1] + extent[3]) / 2
    ring = [[x - 1500, y - 1500], [x + 1500, y - 1500], [x + 1500, y + 1500], [x - 1500, y + 1500], [x - 1500, y - 1500]]
    path = os.path.join(OUT, "lake.geojson")
    with open(path, "w") as file:
        json.dump({"type": "FeatureCollection", "crs": {"type": "name", "properties": {"name": "EPSG:32611"}},
                   "features": [{"type": "Feature", "properties": {},
                                 "geometry": {"type": "Polygon", "coordinates": [ring]}}]}, file)
    return path, [x - 1500, y - 1500, x + 1500, y + 1500]


def watch_water(view, dem, canvas, watch):
    """A lake chosen as water: the view is shaded again with it, and Open in the algorithm carries it."""
    path, bounds = lake(view.views[-1]["extent"])
    water = iface.addVectorLayer(path, "Lake", "ogr")
    watch.expect()
    view.panel.water.setLayer(water)
    yield from watch.until_rendered("the view with the lake")
    report["water"] = dict(describe(view, dem, canvas, "water"), lake=bounds,
                           carried=view.algorithm_parameters().get("WATER") == water.id())
    watch.expect()
    view.panel.water.setLayer(None)
    yield from watch.until_rendered("the view without the lake")
    QgsProject.instance().removeMapLayer(water.id())


def unload():
    """The plugin unloaded: its dock, button, layer and files go."""
    import qgis.utils
    view = live_view()
    folder, layer = view.folder, view.layer.id()
    qgis.utils.unloadPlugin("neural_hillshade")
    report["unloaded"] = {"layer_left": QgsProject.instance().mapLayer(layer) is not None,
                          "folder_left": os.path.exists(folder),
                          "toolbar": [action.text() for action in iface.pluginToolBar().actions()]}


def test_scenario():
    window, canvas = iface.mainWindow(), iface.mapCanvas()
    window.resize(1400, 900)
    window.move(0, 0)
    dem = iface.addRasterLayer(SETTINGS["dem"], "DEM")
    tint(dem)
    canvas.setExtent(dem.extent())
    canvas.refresh()
    view = live_view()
    watch = Watch(view, canvas)
    report["toolbar"] = [action.text() for action in iface.pluginToolBar().actions()]
    view.toggleViewAction().trigger()
    report["dock"] = {"visible": view.isVisible(), "title": view.windowTitle()}
    yield from watch.until_rendered("the first view")
    report["first"] = describe(view, dem, canvas, "first")

    centre = canvas.extent().center()
    watch.expect()
    canvas.setCenter(QgsPointXY(centre.x() + canvas.extent().width() / 4, centre.y() - canvas.extent().height() / 5))
    canvas.refresh()
    yield from watch.until_rendered("the view after a pan")
    report["pan"] = describe(view, dem, canvas, "pan")

    watch.expect()
    canvas.zoomByFactor(0.5)   # in: the view's cells follow the canvas's, down to the DEM's own
    canvas.refresh()
    yield from watch.until_rendered("the view after a zoom")
    report["zoom"] = describe(view, dem, canvas, "zoom")

    watch.expect()
    view.panel.tones["contrast"].setValue(2.0)
    yield from watch.until_rendered("the view after the contrast changed")
    report["contrast"] = describe(view, dem, canvas, "contrast")

    parameters = view.algorithm_parameters()
    report["parameters"] = {name: value for name, value in parameters.items() if name != "INPUT"}
    algorithm = processing.run("neuralhillshade:shade", dict(parameters, OUTPUT=os.path.join(OUT, "algorithm.tif")))
    report["algorithm"] = algorithm["OUTPUT"]
    report["saved_file"] = os.path.join(OUT, "saved.tif")
    view.save_as(report["saved_file"])
    yield from wait_for(lambda: not view.saves, 120, "the view to be saved")
    report["saved"] = [item.text() for item in iface.messageBar().items()]
    iface.messageBar().clearWidgets()

    view.open_in_algorithm()
    yield 1.0
    shown = view.dialog.createProcessingParameters()
    report["dialog"] = {name: value for name, value in shown.items() if name in parameters and name != "INPUT"}
    report["dialog_input"] = shown.get("INPUT") in (dem.id(), dem.source())
    view.dialog.close()

    asked = view.count
    view.panel.number_fields["k_min"].setText("2")
    yield from watch.until_ended(asked, "the view with K min 2 to end")
    report["bad_value"] = {"outcome": view.views[-1]["outcome"], "status": view.panel.status.text()}
    asked = view.count
    view.panel.number_fields["k_min"].setText("")
    yield from watch.until_ended(asked, "the view with K min empty again to end")

    yield from watch_a_view_cancelled(view, watch)
    yield from watch_water(view, dem, canvas, watch)
    yield from pictures(view, dem, canvas, watch)
    report["views"] = view.views
    report["files_in_session_folder"] = sorted(os.listdir(view.folder))
    unload()


def choose_colours(view, name):
    """The panel's colour table, set without the view that its change would start: the next pan's."""
    view.panel.colours.blockSignals(True)
    view.panel.colours.setCurrentText(name)
    view.panel.colours.blockSignals(False)


def bench_scenario():
    """N pans of each colour choice at each zoom on a 1000 x 700 canvas, the choices alternated (each first
    in every other pair); the first view of each choice at each zoom is reported apart."""
    window, canvas = iface.mainWindow(), iface.mapCanvas()
    window.resize(1700, 1000)
    frame = 2 * canvas.frameWidth()   # the map is drawn inside the canvas's frame
    canvas.setFixedSize(BENCH_CANVAS[0] + frame, BENCH_CANVAS[1] + frame)
    dem = iface.addRasterLayer(SETTINGS["dem"], "DEM")
    tint(dem)
    view = live_view()
    watch = Watch(view, canvas)
    extent = dem.extent()
    canvas.setExtent(extent)
    view.toggleViewAction().trigger()
    yield from watch.until_rendered("the first view")
    cell = dem.rasterUnitsPerPixelX()
    drawn = canvas.mapSettings().outputSize()
    report["canvas"] = [drawn.width(), drawn.height()]
    assert tuple(report["canvas"]) == BENCH_CANVAS, f"the map is drawn on {report['canvas']} pixels"
    report["zooms"] = []
    for zoom in BENCH_ZOOMS:
        width, height = BENCH_CANVAS[0] * cell * zoom, BENCH_CANVAS[1] * cell * zoom
        rows = {name: {"zoom": zoom, "colours": name, "total": [], "shaded": [], "core": []} for name in BENCH_COLOURS}
        for number in range(len(BENCH_COLOURS) * (SETTINGS["views"] + 1)):
            row = rows[BENCH_COLOURS[(number + number // 2) % 2]]
            choose_colours(view, row["colours"])
            # pans along a diagonal of the DEM, each to ground the last view did not show
            fraction = (number % 6 + 0.5) / 6
            x = extent.xMinimum() + width / 2 + fraction * max(0.0, extent.width() - width)
            y = extent.yMaximum() - height / 2 - ((number * 5 % 6) + 0.5) / 6 * max(0.0, extent.height() - height)
            # past the quiet time of the last change too: this pan shades at once
            yield from wait_for(lambda: watch.idle() and not canvas.isDrawing(), 120, "quiet")
            watch.expect()
            started = time.perf_counter()
            canvas.setExtent(QgsRectangle(x - width / 2, y - height / 2, x + width / 2, y + height / 2))
            canvas.refresh()
            yield from watch.until_rendered(f"a view at zoom {zoom}")
            entry = view.views[-1]
            seconds = [watch.rendered_at - started, watch.drawn_at - started]
            if "first" not in row:
                row["first"] = seconds
                continue
            row["total"].append(seconds[0])
            row["shaded"].append(seconds[1])
            row["core"].append(entry["seconds"])
            row["cells"] = [view.layer.width(), view.layer.height()]
            row["cell_size"] = entry["cell_size"]
        for row in rows.values():
            row["median"] = statistics.median(row["total"])
            row["median_shaded"] = statistics.median(row["shaded"])
            row["median_core"] = statistics.median(row["core"])
            report["zooms"].append(row)
    report["mupp"] = canvas.mapUnitsPerPixel()


def scenario():
    assert "neural_hillshade" in plugins, f"QGIS did not start the plugin (started: {sorted(plugins)})"
    yield 0.5
    yield from (bench_scenario() if SETTINGS["mode"] == "bench" else test_scenario())
    report["load"] = os.getloadavg()


QTimer.singleShot(500, lambda: qgis_script.run_scenario(scenario(), report, OUT))
