"""Neural Hillshade: Swiss-style relief shading from elevation models with a neural network."""


def classFactory(iface):  # noqa: N802 (QGIS's name)
    from .plugin import NeuralHillshadePlugin
    return NeuralHillshadePlugin(iface)
