"""The dock "Neural hillshade view": while it is open, what the map canvas shows of a DEM is shaded at the
canvas's resolution and drawn above the DEM, grey in Multiply (or the colour relief of a colour table,
in Normal), after each pan, zoom or change of a control. Each view is the algorithm's run with EXTENT =
the canvas's extent and CELL_SIZE = its cells (live_view_geometry), made by core.shade_dem in a QgsTask
(live_view_task) with one ShadingCache for the session; a newer view cancels an older one, which then
never draws."""
import os
import shutil
import tempfile

from qgis.core import (QgsApplication, QgsDataProvider, QgsMultiBandColorRenderer, QgsProject, QgsProviderRegistry,
                       QgsRasterLayer, QgsSingleBandGrayRenderer)
from qgis.gui import QgsDockWidget
from qgis.PyQt.QtCore import QTimer, pyqtSignal
from qgis.PyQt.QtWidgets import QFileDialog

from .colour_algorithm import style_as_colour_relief
from .core import (Report, ShadeOptions, ShadingCache, ShadingError, choose_model, load_colour_table, parameter_named,
                   shipped_models)
from .live_view_geometry import OutsideTheDem, canvas_view
from .live_view_panel import TONES, LiveViewPanel
from .live_view_task import TITLE, Shading, ShadingTask
from .provider import NeuralHillshadeProvider
from .shade_algorithm import style_as_shading

LAYER_NAME = "Neural hillshade view"
ALGORITHM, COLOUR_ALGORITHM = f"{NeuralHillshadeProvider.ID}:shade", f"{NeuralHillshadeProvider.ID}:colour"
QUIET_MS = 150   # changes closer together than this (a wheel zoom, typing) make one view, after the last
KEPT_VIEWS = 100   # the views whose story is kept (the tests read it)
CARRIED = ("cell_size", "azimuth", "k_min", "k_max", "z_factor", *TONES)   # what "Open in the algorithm" carries
# how a view layer is drawn, by whether it is a colour relief: its renderer, and the style that sets it
STYLES = {False: (QgsSingleBandGrayRenderer, style_as_shading),
          True: (QgsMultiBandColorRenderer, style_as_colour_relief)}


def cache_folder():
    """Where the core keeps what it builds once per DEM (pyramids): the QGIS profile's cache."""
    folder = os.path.join(QgsApplication.qgisSettingsDirPath(), "cache", "neural_hillshade")
    os.makedirs(folder, exist_ok=True)
    return folder


class ViewProblem(Exception):
    """Why no view can be shaded now, in the words the status line shows."""


def _water_file(layer):
    """(file, layer name or None) of a polygon layer that the core's OGR reads as it is."""
    if layer is None:
        return None, None
    if layer.providerType() != "ogr":
        raise ViewProblem(f"The water layer {layer.name()} is not a file: save it as a GeoPackage first.")
    parts = QgsProviderRegistry.instance().decodeUri("ogr", layer.source())
    return parts["path"], parts.get("layerName") or None


class LiveView(QgsDockWidget):
    drawn = pyqtSignal(str)   # the file of the view just drawn (the layer's new source)

    def __init__(self, iface):
        super().__init__("Neural hillshade view", iface.mainWindow())
        self.setObjectName("NeuralHillshadeView")
        self.iface, self.canvas = iface, iface.mapCanvas()
        self.models = shipped_models()
        self.panel = LiveViewPanel(self.models)
        self.setWidget(self.panel)
        self.folder = tempfile.mkdtemp(prefix="neural_hillshade_view_")
        self.cache = ShadingCache(cache_folder())
        self.layer, self.layer_dem, self.running, self.dialog = None, None, None, None
        self.saves = []   # the saves under way (QGIS needs them kept)
        self.pending, self.burst, self.count = False, False, 0
        self.views = []   # what became of each view: its number, extent, cells, file and outcome
        self.timer = QTimer(self)
        self.timer.setSingleShot(True)
        self.timer.setInterval(QUIET_MS)
        self.timer.timeout.connect(self.quiet)
        # the DEM list told after QGIS has removed layers; the dock's own timer dies with it, so it never
        # fires into a dock already unloaded (a free single shot would, and Qt would abort)
        self.after_removal = QTimer(self)
        self.after_removal.setSingleShot(True)
        self.after_removal.setInterval(0)
        self.after_removal.timeout.connect(self.keep_the_view_out_of_the_dems)
        self.canvas.extentsChanged.connect(self.schedule)
        self.panel.changed.connect(self.schedule)
        self.panel.dem.layerChanged.connect(self.schedule)
        self.panel.save.clicked.connect(self.choose_file_and_save)
        self.panel.open_algorithm.clicked.connect(self.open_in_algorithm)
        self.visibilityChanged.connect(self.schedule)
        QgsProject.instance().layerWillBeRemoved.connect(self.layer_removed)
        QgsApplication.instance().aboutToQuit.connect(self.remove_files)   # QGIS may quit without unloading

    def schedule(self):
        """A change: shade at once, unless it comes within a burst of changes; then once the burst ends."""
        if not self.isVisible():
            return
        if self.timer.isActive():
            self.burst = True
        else:
            self.burst = False
            self.refresh()
        self.timer.start()

    def quiet(self):
        if self.burst and self.isVisible():
            self.refresh()

    def refresh(self):
        """A view of what the canvas shows now; an older one still shading is cancelled and this one
        starts when it has stopped (one view shades at a time, with the session's cache)."""
        self.pending = True
        if self.running is not None:
            self.running.cancel()
        else:
            self.start_view()

    def start_view(self):
        self.pending = False
        path = os.path.join(self.folder, f"view_{self.count + 1}.tif")
        try:
            shading, view = self.shading(path)
        except (ViewProblem, OutsideTheDem, ShadingError, ValueError) as problem:
            self.panel.status.setText(str(problem))
            return
        self.count += 1
        self.views.append({"number": self.count, "extent": view.extent, "cell_size": view.cell_size, "path": path,
                           "outcome": "shading"})
        del self.views[:-KEPT_VIEWS]
        self.running = ShadingTask(f"{LAYER_NAME} {self.count}", shading, self.cache, self.view_done)
        self.running.number = self.count
        self.panel.status.setText("Shading the view…")
        QgsApplication.taskManager().addTask(self.running)

    def dem(self):
        dem = self.panel.dem.currentLayer()
        if dem is None:
            raise ViewProblem("Choose an elevation layer: the view shades what the map shows of it.")
        if dem.providerType() != "gdal":
            raise ViewProblem(f"The layer {dem.name()} is not a file raster (provider {dem.providerType()}); save "
                              "it as a GeoTIFF first.")
        return dem

    def shading(self, output):
        """(the core's call that shades the canvas's view into `output`, the View). Raises ViewProblem,
        OutsideTheDem, ShadingError (no model) or ValueError (a field that holds no number)."""
        dem = self.dem()
        view = canvas_view(self.canvas.mapSettings(), dem, QgsProject.instance().transformContext())
        water, water_layer = _water_file(self.panel.water.currentLayer())
        options = ShadeOptions(extent=view.extent, cell_size=view.cell_size, water=water, water_layer=water_layer,
                               **self.panel.values())
        model = choose_model(self.models, self.panel.model_name(), None, None, Report())
        colours = self.panel.colour_table()
        # read here, so that a table that cannot be read is said before a view starts and the last one stays
        table = None if colours is None else load_colour_table(colours)
        return Shading(dem.source(), output, model, options, table), view

    def view_done(self, task):
        self.running = None
        entry = next(entry for entry in self.views if entry["number"] == task.number)
        # a view superseded while it ended, or of a DEM no longer chosen, is as cancelled: only the newest draws
        dem = self.panel.dem.currentLayer()
        stale = self.pending or dem is None or dem.source() != task.shading.dem
        entry["outcome"] = "cancelled" if stale and task.outcome == "shaded" else task.outcome
        entry["ended"] = task.outcome   # what the task itself saw: "cancelled" when the core stopped
        entry["seconds"] = task.result.seconds if task.result else None   # shade_dem's own time
        if entry["outcome"] == "shaded":
            self.draw(task, dem)
        else:
            self.remove_file(entry["path"])
            if task.outcome == "failed":
                self.panel.status.setText(task.error)
        if self.pending:
            self.start_view()

    def draw(self, task, dem):
        """The view's file becomes the view layer's source (the layer made above the DEM the first time)."""
        path = task.result.path
        renderer, style = STYLES[task.shading.colours is not None]
        if self.layer is not None and self.layer_dem != dem.id():
            QgsProject.instance().removeMapLayer(self.layer.id())   # made above the DEM of the last view
        if self.layer is None:
            self.layer = QgsRasterLayer(path, LAYER_NAME, "gdal")
            style(self.layer)
            self.insert_above(dem, self.layer)
            self.layer_dem = dem.id()
            self.keep_the_view_out_of_the_dems()
        else:
            previous = self.layer.source()
            self.layer.setDataSource(path, LAYER_NAME, "gdal", QgsDataProvider.ProviderOptions())
            if not isinstance(self.layer.renderer(), renderer):   # grey after colour or back (QGIS keeps it)
                style(self.layer)
            self.layer.triggerRepaint()
            self.remove_file(previous)
        result, warnings = task.result, task.report.warnings
        self.panel.status.setText(
            f"View of {self.layer.width()} x {self.layer.height()} cells of {result.cell_size_m:.3g} m, shaded in "
            f"{result.seconds:.2f} s." + (f" {warnings[-1]}" if warnings else ""))
        self.drawn.emit(path)

    @staticmethod
    def insert_above(dem, layer):
        project = QgsProject.instance()
        node = project.layerTreeRoot().findLayer(dem.id())
        parent = node.parent() if node else project.layerTreeRoot()
        project.addMapLayer(layer, False)
        parent.insertLayer(parent.children().index(node) if node else 0, layer)

    def remove_file(self, path):
        if path.startswith(self.folder + os.sep) and os.path.exists(path):
            os.remove(path)

    def layer_removed(self, layer_id):
        """The view layer taken away (by the user, or with the project): the next view makes a new one."""
        if self.layer is not None and self.layer.id() == layer_id:
            self.remove_file(self.layer.source())
            self.layer = None
            # not while QGIS removes layers: the combo box's model is changing
            self.after_removal.start()

    def keep_the_view_out_of_the_dems(self):
        self.panel.dem.setExceptedLayerList([self.layer] if self.layer is not None else [])

    def algorithm_parameters(self):
        """The algorithm's parameters that shade the current view: INPUT, EXTENT, CELL_SIZE, every control
        (and COLOURS, for the colour relief's algorithm)."""
        shading, _ = self.shading(os.path.join(self.folder, "unused.tif"))
        dem, options = self.dem(), shading.options
        x_min, y_min, x_max, y_max = options.extent
        crs = f" [{dem.crs().authid()}]" if dem.crs().authid() else ""
        parameters = {"INPUT": dem.id(), "EXTENT": f"{x_min!r},{x_max!r},{y_min!r},{y_max!r}{crs}",
                      "MODEL": self.panel.model_name()}
        parameters.update({parameter_named(name).processing_name: getattr(options, name) for name in CARRIED
                           if getattr(options, name) is not None})
        if self.panel.water.currentLayer() is not None:
            parameters["WATER"] = self.panel.water.currentLayer().id()
        if shading.colours is not None:
            parameters["COLOURS"] = self.panel.colour_table()
        return parameters

    def open_in_algorithm(self):
        import processing   # QGIS's Processing plugin, loaded by the time a button is pressed
        try:
            parameters = self.algorithm_parameters()
        except (ViewProblem, OutsideTheDem, ShadingError, ValueError) as problem:
            self.panel.status.setText(str(problem))
            return
        self.dialog = processing.createAlgorithmDialog(COLOUR_ALGORITHM if "COLOURS" in parameters else ALGORITHM,
                                                       parameters)
        self.dialog.show()

    def choose_file_and_save(self):
        path, _ = QFileDialog.getSaveFileName(self, "Save the view as GeoTIFF", "", "GeoTIFF (*.tif *.tiff)")
        if path:
            self.save_as(path if path.lower().endswith((".tif", ".tiff")) else path + ".tif")

    def save_as(self, path):
        """Shades the current view's extent on its cells into the GeoTIFF at `path`, in the background."""
        try:
            shading, _ = self.shading(path)
        except (ViewProblem, OutsideTheDem, ShadingError, ValueError) as problem:
            self.panel.status.setText(str(problem))
            return
        self.saves.append(ShadingTask(f"Saving the {LAYER_NAME.lower()}", shading, self.cache, self.saved))
        QgsApplication.taskManager().addTask(self.saves[-1])

    def saved(self, task):
        self.saves.remove(task)
        bar = self.iface.messageBar()
        if task.outcome == "shaded":
            bar.pushSuccess(TITLE, f"The view is saved as {task.result.path}.")
        elif task.outcome == "failed":
            bar.pushWarning(TITLE, f"The view was not saved: {task.error}")

    def remove_files(self):
        shutil.rmtree(self.folder, ignore_errors=True)

    def close_session(self):
        """Unload: stop shading, take the view layer away and remove the session's files."""
        self.timer.stop()
        self.after_removal.stop()
        self.canvas.extentsChanged.disconnect(self.schedule)
        QgsProject.instance().layerWillBeRemoved.disconnect(self.layer_removed)
        for task in [task for task in (self.running, *self.saves) if task is not None]:
            task.on_done = lambda task: None
            task.cancel()
        if self.layer is not None:
            QgsProject.instance().removeMapLayer(self.layer.id())
        QgsApplication.instance().aboutToQuit.disconnect(self.remove_files)
        self.remove_files()
        self.iface.removeDockWidget(self)
        self.deleteLater()
