"""Drives a real desktop QGIS with the plugin: started by run_desktop_qgis.py as
`qgis --code tests/gui/desktop_qgis.py`, with NEURAL_HILLSHADE_DESKTOP holding its settings as JSON:
{"dem": DEM, "out": FOLDER, "offer": true|false, "gui": this folder}.

With "offer", QGIS's Python has no onnxruntime: the plugin's offer must appear, is answered Install
and the installation must finish. Then the DEM is loaded (tinted), the Processing dialog of
neuralhillshade:shade is shown and grabbed, the algorithm runs with the dialog's defaults
(processing.runAndLoadResults) and the main window is grabbed with the result above the DEM.
FOLDER/report.json tells what was seen ("error" holds the traceback of a failure), the screenshots
go to FOLDER (offer.png, dialog.png, dialog_controls.png, canvas.png), and QGIS quits.
"""
import json
import os
import sys

import processing
from qgis.core import QgsApplication, QgsProject
from qgis.PyQt.QtCore import QPoint, QTimer
from qgis.PyQt.QtGui import QPainter
from qgis.PyQt.QtWidgets import QApplication, QMessageBox, QProgressDialog, QScrollArea
from qgis.utils import iface, plugins

ALGORITHM = "neuralhillshade:shade"
PLUGIN = "neural_hillshade"
SETTINGS = json.loads(os.environ["NEURAL_HILLSHADE_DESKTOP"])
sys.path.insert(0, SETTINGS["gui"])   # QGIS runs this file's text: no __file__ to find its neighbours by
import qgis_script  # noqa: E402
from qgis_script import tint, wait_for  # noqa: E402

report = {}


def save(widget, name):
    qgis_script.save(widget, SETTINGS["out"], name, report)


def visible(kind):
    shown = [widget for widget in QApplication.topLevelWidgets() if isinstance(widget, kind) and widget.isVisible()]
    return shown[0] if shown else None


def answer_the_offer():
    box = yield from wait_for(lambda: visible(QMessageBox), 30, "the offer to install onnxruntime")
    report["offer"] = {"text": box.text(), "informative": box.informativeText(), "details": box.detailedText(),
                       "buttons": [button.text() for button in box.buttons()]}
    yield 0.3
    save(box, "offer.png")
    next(button for button in box.buttons() if button.text() == "Install").click()
    yield from wait_for(lambda: visible(QProgressDialog), 10, "the installation's progress dialog")
    yield from wait_for(lambda: not visible(QProgressDialog), 240, "the installation to finish")
    failure = visible(QMessageBox)
    assert failure is None, f"the installation failed: {failure.text()}"
    report["installed"] = [item.text() for item in iface.messageBar().items()]


def scenario():
    window = iface.mainWindow()
    window.resize(1400, 900)
    window.move(0, 0)
    assert PLUGIN in plugins, f"QGIS did not start the plugin (started: {sorted(plugins)})"
    if SETTINGS["offer"]:
        yield from answer_the_offer()
    dem = iface.addRasterLayer(SETTINGS["dem"], "DEM")
    assert dem and dem.isValid(), f"QGIS could not load {SETTINGS['dem']}"
    tint(dem)

    dialog = processing.createAlgorithmDialog(ALGORITHM, {"INPUT": dem.id()})
    assert dialog is not None, f"no dialog for {ALGORITHM}: the provider is not registered"
    dialog.show()
    yield 1.0
    wrappers = dialog.mainWidget().wrappers
    report["dialog"] = {"title": dialog.windowTitle(), "parameters": sorted(wrappers),
                        "labels": [wrapper.wrappedLabel().text() for wrapper in wrappers.values()
                                   if wrapper.wrappedLabel() is not None]}
    save(dialog, "dialog.png")
    # the cartographer's controls, further down the same panel
    label = wrappers["MAP_SCALE"].wrappedLabel()
    yield 0.5
    panel = next(area for area in dialog.findChildren(QScrollArea)
                 if area.widget().isAncestorOf(label) and area.verticalScrollBar().maximum() > 0)
    scroll = panel.verticalScrollBar()
    scroll.setValue(min(scroll.maximum(), label.mapTo(panel.widget(), QPoint(0, 0)).y()))
    report["controls_scrolled_to"] = [scroll.value(), scroll.maximum()]
    yield 0.5
    save(dialog, "dialog_controls.png")
    dialog.close()

    results = processing.runAndLoadResults(ALGORITHM, {"INPUT": dem.id(), "OUTPUT": "TEMPORARY_OUTPUT"})
    assert results, f"{ALGORITHM} failed"
    report["output"] = results["OUTPUT"]
    order = QgsProject.instance().layerTreeRoot().layerOrder()
    shading = next((layer for layer in order if layer.source() == results["OUTPUT"]), None)
    report["layers"] = [layer.name() for layer in order]   # top first
    assert shading is not None, f"the result {results['OUTPUT']} is not in the project's layers {report['layers']}"
    stats = shading.dataProvider().bandStatistics(1)
    report["shading"] = {"name": shading.name(), "valid": shading.isValid(),
                         "above_dem": order.index(shading) < order.index(dem),
                         "multiply": shading.blendMode() == QPainter.CompositionMode.CompositionMode_Multiply,
                         "cells": [shading.width(), shading.height()], "dem_cells": [dem.width(), dem.height()],
                         "range": [stats.minimumValue, stats.maximumValue]}
    canvas = iface.mapCanvas()
    canvas.setExtent(dem.extent())
    canvas.refresh()
    yield 0.5
    yield from wait_for(lambda: not canvas.isDrawing(), 30, "the map canvas to render")
    # what the message bar said (PROJ's datum-grid warning for the NAD27 DEM, the installation), then cleared
    report["messages"] = [item.text() for item in iface.messageBar().items()]
    iface.messageBar().clearWidgets()
    yield 0.5
    save(window, "canvas.png")
    # where the algorithm imported onnxruntime from: the profile's folder after an installation
    report["onnxruntime"] = {"file": sys.modules["onnxruntime"].__file__,
                             "profile": QgsApplication.qgisSettingsDirPath()}


QTimer.singleShot(500, lambda: qgis_script.run_scenario(scenario(), report, SETTINGS["out"]))
