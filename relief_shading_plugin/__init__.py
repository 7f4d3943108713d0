"""Neural Hillshade: Swiss-style relief shading from elevation models with a neural network."""


def classFactory(iface):  # noqa: N802 (QGIS's name)
    # desktop QGIS, qgis_process and processing.run all start here: the profile's dependency folder
    # (onnxruntime installed by the plugin) goes on sys.path before anything imports onnxruntime
    from qgis.core import QgsApplication

    from .dependencies import add_to_path
    add_to_path(QgsApplication.qgisSettingsDirPath())
    from .plugin import NeuralHillshadePlugin
    return NeuralHillshadePlugin(iface)
