"""The Toolbox dialog of "Neural hillshade", built by QGIS's own Processing GUI, and a run with the
parameters it hands over. A separate process: the GUI needs a QgsApplication with widgets, which
the pytest-qgis session (qgis_gui_enabled = false) does not have.

    python tests/gui/toolbox_dialog.py DEM OUTPUT

It prints, as JSON, what the dialog shows before any value is set: each parameter's label and the
text of its spin box (None for other widgets), and the help panel as plain text.
"""
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
from qgis.core import QgsApplication, QgsProcessingFeedback  # noqa: E402

application = QgsApplication([], True)
application.initQgis()
sys.path.insert(0, os.path.join(QgsApplication.pkgDataPath(), "python", "plugins"))
import processing  # noqa: E402
from processing.core.Processing import Processing  # noqa: E402
from processing.gui.AlgorithmDialog import AlgorithmDialog  # noqa: E402
from qgis.PyQt.QtWidgets import QAbstractSpinBox, QTextBrowser  # noqa: E402

from relief_shading_plugin.provider import NeuralHillshadeProvider  # noqa: E402

Processing.initialize()
provider = NeuralHillshadeProvider()
QgsApplication.processingRegistry().addProvider(provider)
algorithm = QgsApplication.processingRegistry().createAlgorithmById("neuralhillshade:shade")
dialog = AlgorithmDialog(algorithm, False, None)
shown = {}
for name, wrapper in dialog.mainWidget().wrappers.items():
    widget = wrapper.wrappedWidget()
    # a check box is its own label
    shown[name] = [(wrapper.wrappedLabel() or widget).text(), widget.text() if isinstance(widget, QAbstractSpinBox) else None]
print("widgets:", json.dumps(shown))
print("help:", json.dumps(dialog.findChild(QTextBrowser, "textShortHelp").toPlainText()))
dialog.setParameters({"INPUT": sys.argv[1], "AZIMUTH": 135, "OUTPUT": sys.argv[2]})
parameters = dialog.createProcessingParameters()
print("dialog:", dialog.windowTitle(), sorted(parameters))
result = processing.run(algorithm, parameters, feedback=QgsProcessingFeedback())
print("output:", result["OUTPUT"])
