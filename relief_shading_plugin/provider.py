"""The Processing provider "Neural Hillshade"."""
import os

from qgis.core import QgsProcessingProvider
from qgis.PyQt.QtGui import QIcon

from .colour_algorithm import ColourAlgorithm
from .shade_algorithm import ShadeAlgorithm

ICON = os.path.join(os.path.dirname(__file__), "icon.png")


class NeuralHillshadeProvider(QgsProcessingProvider):
    ID = "neuralhillshade"

    def id(self):
        return self.ID

    def name(self):
        return "Neural Hillshade"

    def longName(self):  # noqa: N802 (QGIS's name)
        return "Neural Hillshade: relief shading with neural networks"

    def icon(self):
        return QIcon(ICON)

    def supportedOutputRasterLayerExtensions(self):  # noqa: N802
        return ["tif"]   # the shading and the colour relief are always 8-bit GeoTIFFs

    def loadAlgorithms(self):  # noqa: N802
        self.addAlgorithm(ShadeAlgorithm())
        self.addAlgorithm(ColourAlgorithm())
