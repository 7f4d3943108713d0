"""The Processing algorithm "Swiss-style colour relief": a thin adapter from parameters to core.colour_dem,
with the parameters of Neural hillshade (read as ShadeAlgorithm reads them) and the shading and colour table."""
from qgis.core import (QgsMultiBandColorRenderer, QgsProcessingLayerPostProcessorInterface,
                       QgsProcessingParameterFile, QgsProcessingParameterRasterLayer)
from qgis.PyQt.QtGui import QPainter

from .core import colour_dem, colour_run_parameters, parameter_named
from .shade_algorithm import NEURAL_SHADING, ShadeAlgorithm, algorithm_help

COLOUR_ALGORITHM_PARAMETERS = [parameter for parameter in colour_run_parameters() if parameter.processing]
COLOUR_RELIEF = ("Jenny, B. and Hurni, L. (2006), Swiss-style colour relief shading modulated by elevation and by "
                 "exposure to illumination, The Cartographic Journal 43(3).")
HELP = algorithm_help(
    "Draws a Swiss-style colour relief: the neural relief shading coloured by the light and by elevation, as on "
    "the Swiss national maps and in Imhof's reliefs. A colour table gives each pair of grey and elevation its "
    "colour: in the shipped swiss table, slopes in the light are warm and yellowish and those in shadow "
    "blue-violet, the highest ground has the brightest lights and the darkest shadows, and the colours grow more "
    "neutral towards the lowlands, whose valley floors take a medium tone. The result is a colour image, "
    "transparent where there is no data, to put beneath the lines and names of a map.",
    COLOUR_ALGORITHM_PARAMETERS, [COLOUR_RELIEF, NEURAL_SHADING])


def style_as_colour_relief(layer):
    """Shows a colour relief layer as the colour image it is: red, green, blue and alpha, in Normal blend mode."""
    renderer = QgsMultiBandColorRenderer(layer.dataProvider(), 1, 2, 3)
    renderer.setAlphaBand(4)
    layer.setRenderer(renderer)
    layer.setBlendMode(QPainter.CompositionMode.CompositionMode_SourceOver)
    layer.triggerRepaint()


class ColourReliefStyle(QgsProcessingLayerPostProcessorInterface):
    """Shows the result as the colour image it is, in Normal blend mode."""

    def postProcessLayer(self, layer, context, feedback):  # noqa: N802 (QGIS's name)
        style_as_colour_relief(layer)


class ColourAlgorithm(ShadeAlgorithm):
    style = ColourReliefStyle()

    def name(self):
        return "colour"

    def displayName(self):  # noqa: N802 (QGIS's names)
        return "Swiss-style colour relief"

    def shortDescription(self):  # noqa: N802
        return "The neural relief shading coloured by light and elevation, as on the Swiss maps."

    def shortHelpString(self):  # noqa: N802
        return HELP

    def tags(self):
        return [*super().tags(), "colour relief", "color relief", "hypsometric tints", "imhof"]

    def createInstance(self):  # noqa: N802
        return ColourAlgorithm()

    def table(self):
        return COLOUR_ALGORITHM_PARAMETERS

    def definition(self, parameter):
        if parameter.kind == "shading":
            return QgsProcessingParameterRasterLayer(parameter.processing_name, parameter.label, optional=True)
        if parameter.kind == "colours":   # a shipped table's name, or a file: the file widget takes either, where
            # its filter matches a name without extension (QGIS's own, *.*, does not); optional, as QGIS 3.22
            # checks a value left out, not the default it takes
            return QgsProcessingParameterFile(parameter.processing_name, parameter.label,
                                              defaultValue=parameter.default, optional=True,
                                              fileFilter="Colour tables (*.png *.csv);;All files (*)")
        return super().definition(parameter)

    def run_core(self, layer, output, parameters, context, options, report):
        shading = None
        if parameters.get("SHADING") not in (None, ""):
            shading = self.file_raster(parameters, "SHADING", context, "The shading", "a grey shading").source()
        colours = self.parameterAsFile(parameters, "COLOURS", context) or parameter_named("colours").default
        model = None if shading else self._model(parameters, context, options, report)
        return colour_dem(layer.source(), output, colours, model, options, shading, report)
