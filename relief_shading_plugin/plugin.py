"""The QGIS plugin: it registers the Processing provider, adds the dock "Neural hillshade view" (live_view.py)
with its button and menu entry, and, in desktop QGIS whose Python lacks onnxruntime, offers to install it
into the user's QGIS profile (dependencies.py does the work)."""
import numpy
from qgis.core import Qgis, QgsApplication, QgsMessageLog, QgsTask
from qgis.PyQt.QtCore import Qt, QTimer
from qgis.PyQt.QtGui import QIcon
from qgis.PyQt.QtWidgets import QMessageBox, QProgressDialog

from . import dependencies
from .live_view import LAYER_NAME, LiveView
from .provider import ICON, NeuralHillshadeProvider

TITLE = "Neural Hillshade"


def log(line, level=Qgis.MessageLevel.Info):
    QgsMessageLog.logMessage(line, TITLE, level)   # thread-safe: pip's lines come from a task


class NeuralHillshadePlugin:
    def __init__(self, iface):
        self.iface = iface
        self.provider = None
        self.task = None
        self.progress = None
        self.live_view = None

    def initProcessing(self):  # noqa: N802 (QGIS's name)
        self.provider = NeuralHillshadeProvider()
        QgsApplication.processingRegistry().addProvider(self.provider)

    def initGui(self):  # noqa: N802
        self.initProcessing()
        self.live_view = LiveView(self.iface)
        self.iface.addDockWidget(Qt.DockWidgetArea.RightDockWidgetArea, self.live_view)
        self.live_view.hide()
        toggle = self.live_view.toggleViewAction()   # checked while the dock is open
        toggle.setIcon(QIcon(ICON))
        toggle.setText(LAYER_NAME)
        toggle.setToolTip("Shade what the map shows, live, as you pan, zoom and change the settings")
        self.iface.addToolBarIcon(toggle)
        self.iface.addPluginToRasterMenu(TITLE, toggle)
        if not dependencies.onnxruntime_found():
            # once QGIS has started (the start, and a project or script given to it, not held up), or
            # at once when the plugin is enabled in a running QGIS
            if self.iface.mainWindow().isVisible():
                self.offer_soon()
            else:
                self.iface.initializationCompleted.connect(self.offer_soon)

    def unload(self):
        if self.live_view is not None:
            toggle = self.live_view.toggleViewAction()
            self.iface.removeToolBarIcon(toggle)
            self.iface.removePluginRasterMenu(TITLE, toggle)
            self.live_view.close_session()
            self.live_view = None
        registry = QgsApplication.processingRegistry()
        if registry.providerById(NeuralHillshadeProvider.ID):
            registry.removeProvider(NeuralHillshadeProvider.ID)
        self.provider = None

    def offer_soon(self):
        QTimer.singleShot(0, self.offer_install)

    def offer_install(self):
        """Install / Not now; Not now asks again at the next start."""
        profile = QgsApplication.qgisSettingsDirPath()
        box = QMessageBox(QMessageBox.Icon.Question, TITLE,
                          "Neural Hillshade shades with the Python package onnxruntime, which the Python of "
                          "QGIS does not have. Install it now?", QMessageBox.StandardButton.NoButton,
                          self.iface.mainWindow())
        box.setInformativeText(
            f"pip of QGIS's Python ({dependencies.find_python() or 'not found'}) downloads onnxruntime (about "
            f"30 MB) and installs it into your QGIS profile, in {dependencies.target_folder(profile)}. QGIS's "
            f"own Python packages, numpy {numpy.__version__} included, stay as they are. Without "
            "internet, install it by hand: Show Details gives the command.")
        box.setDetailedText(f"To install onnxruntime by hand, {dependencies.install_hint()}.")
        install = box.addButton("Install", QMessageBox.ButtonRole.AcceptRole)
        box.addButton("Not now", QMessageBox.ButtonRole.RejectRole)
        box.exec()
        if box.clickedButton() == install:
            self.install(profile)

    def install(self, profile):
        """pip in a background task, a busy progress dialog with Cancel, pip's lines in the message log."""
        self.progress = QProgressDialog("Installing onnxruntime into your QGIS profile. pip's messages: View > "
                                        f"Panels > Log Messages, tab {TITLE}.", "Cancel", 0, 0, self.iface.mainWindow())
        self.progress.setWindowTitle(TITLE)
        self.progress.setWindowModality(Qt.WindowModality.WindowModal)
        self.progress.setMinimumDuration(0)
        self.task = QgsTask.fromFunction("Installing onnxruntime for Neural Hillshade", self.run_install, profile,
                                         on_finished=self.installed)
        self.progress.canceled.connect(self.task.cancel)
        self.progress.show()
        QgsApplication.taskManager().addTask(self.task)

    @staticmethod
    def run_install(task, profile):
        return dependencies.install(profile, log=log, cancelled=task.isCanceled)

    def installed(self, exception, version=None):
        self.progress.hide()   # not close(): closing a progress dialog emits canceled
        self.progress.deleteLater()
        if exception is None:
            self.iface.messageBar().pushSuccess(TITLE, f"onnxruntime {version} is installed in your QGIS profile: "
                                                       "Neural hillshade is ready, no restart needed.")
        else:
            log(str(exception), Qgis.MessageLevel.Critical)
            QMessageBox.warning(self.iface.mainWindow(), TITLE, str(exception))
