"""The QGIS plugin: it only registers the Processing provider."""
from qgis.core import QgsApplication

from .provider import NeuralHillshadeProvider


class NeuralHillshadePlugin:
    def __init__(self, iface):
        self.iface = iface
        self.provider = None

    def initProcessing(self):  # noqa: N802 (QGIS's name)
        self.provider = NeuralHillshadeProvider()
        QgsApplication.processingRegistry().addProvider(self.provider)

    def initGui(self):  # noqa: N802
        self.initProcessing()

    def unload(self):
        registry = QgsApplication.processingRegistry()
        if registry.providerById(NeuralHillshadeProvider.ID):
            registry.removeProvider(NeuralHillshadeProvider.ID)
        self.provider = None
