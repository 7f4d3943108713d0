"""The Processing algorithm "Neural hillshade": a thin adapter from parameters to core.shade_dem."""
import os

from qgis.core import (Qgis, QgsContrastEnhancement, QgsProcessing, QgsProcessingAlgorithm,
                       QgsProcessingException, QgsProcessingLayerPostProcessorInterface,
                       QgsProcessingParameterBand, QgsProcessingParameterDefinition,
                       QgsProcessingParameterEnum, QgsProcessingParameterFile,
                       QgsProcessingParameterNumber, QgsProcessingParameterRasterDestination,
                       QgsProcessingParameterRasterLayer, QgsSingleBandGrayRenderer)
from qgis.PyQt.QtGui import QIcon, QPainter

from .core import Cancelled, Report, ShadeOptions, ShadingError, shade_dem
from .core.model import PRECISIONS, shipped_models

ICON = os.path.join(os.path.dirname(__file__), "icon.png")

# QGIS 3.36 moved these enums to Qgis and QGIS 4 drops the old names: take whichever this QGIS has
if hasattr(Qgis, "ProcessingNumberParameterType"):
    INTEGER, DOUBLE = Qgis.ProcessingNumberParameterType.Integer, Qgis.ProcessingNumberParameterType.Double
    ADVANCED = Qgis.ProcessingParameterFlag.Advanced
else:
    INTEGER, DOUBLE = QgsProcessingParameterNumber.Type.Integer, QgsProcessingParameterNumber.Type.Double
    ADVANCED = QgsProcessingParameterDefinition.Flag.FlagAdvanced

HELP = """<p>Draws a relief shading in the manner of Swiss manual relief: a neural network trained on
hand-drawn shading generalises the terrain, turns the light locally to model each landform and gives
high mountains more contrast than lowlands. The result is a grey image (1 = darkest, 255 = white,
0 = no data) on the grid of the elevation model, ready to multiply over a map.</p>
<h3>Controls</h3>
<dl>
<dt>Elevation model, band</dt><dd>Any DEM GDAL reads, in a projected or geographic CRS. Holes (nodata) are
filled for shading and stay empty in the result.</dd>
<dt>Model / custom model file</dt><dd>The network that shades. The shipped network learnt from
swisstopo's 1:100,000 relief; "analytic_lambert" is a plain Lambert shading, not a network. A custom
.onnx file, e.g. one trained with <i>make train</i> on your own manual relief, overrides the choice.</dd>
<dt>Light azimuth</dt><dd>Where the light comes from, in degrees clockwise from north. Empty: the direction
the network was trained with (315, upper left, the cartographic convention). The DEM is turned, shaded
and turned back, so the network's style is kept for any direction; 135 lights from the lower right
(which makes relief look inverted to most readers).</dd>
<dt>K min / K max (relative elevation range)</dt><dd>The network gives high terrain more contrast than low
terrain, judged by elevation on a 0-1 scale. Empty: the model's range (0-1), right for mountains. For
lowlands or rounded hills lower K max: at 0.2 the network treats the terrain as low, soft country and
shades it with gentle transitions instead of craggy alpine contrast. Raise K min (e.g. 0.3) for high
terrain without lowland.</dd>
<dt>Z min / Z max</dt><dd>The elevations mapped to K min and K max. Empty: the DEM's own lowest and highest
elevation. Give the same values to adjacent DEMs shaded separately so that their tones match.</dd>
<dt>Cell size</dt><dd>Resamples the DEM to cells of this many metres before shading; the result has these
cells. Coarser cells remove small landforms: the network then generalises as for a smaller map scale
(e.g. 50 m for 1:250,000). Empty: the DEM's own resolution (geographic DEMs are resampled to cells square
on the ground). Stay within 10x of the network's training cell size.</dd>
<dt>Blending (advanced)</dt><dd>Width in cells of the seam where neighbouring tiles cross-fade.</dd>
<dt>Tile size (advanced)</dt><dd>Input cells of each tile. Empty: large tiles of 768 to 1280
cells, the size that wastes the fewest cells on this raster (fastest). The model's own size (256) reproduces
the tiling of the paper.</dd>
<dt>Precision (advanced)</dt><dd>"auto" runs a model's int8 version (MODEL.int8.onnx beside it) where
there is one and the processor has int8 dot-product instructions; "float" always the full-precision model.
The shipped networks have no int8 version: quantised, they stray too far from the float shading.</dd>
</dl>
<p>Method: Jenny, B., Heitzler, M., Singh, D., Farmakis-Serebryakova, M., Liu, J. C. and Hurni, L. (2021),
Cartographic Relief Shading with Neural Networks, IEEE TVCG 27(2).</p>"""


class GreyShadingStyle(QgsProcessingLayerPostProcessorInterface):
    """Shows the result as a plain grey shading, multiplied over the layers beneath it."""

    def postProcessLayer(self, layer, context, feedback):  # noqa: N802 (QGIS's name)
        renderer = QgsSingleBandGrayRenderer(layer.dataProvider(), 1)
        stretch = QgsContrastEnhancement(layer.dataProvider().dataType(1))
        stretch.setContrastEnhancementAlgorithm(
            QgsContrastEnhancement.ContrastEnhancementAlgorithm.StretchToMinimumMaximum)
        stretch.setMinimumValue(1)
        stretch.setMaximumValue(255)
        renderer.setContrastEnhancement(stretch)
        layer.setRenderer(renderer)
        layer.setBlendMode(QPainter.CompositionMode.CompositionMode_Multiply)
        layer.triggerRepaint()


class FeedbackReport(Report):
    def __init__(self, feedback):
        self.feedback = feedback

    def info(self, message):
        self.feedback.pushInfo(message)

    def warning(self, message):
        self.feedback.pushWarning(message)

    def progress(self, fraction):
        self.feedback.setProgress(100.0 * fraction)

    def cancelled(self):
        return self.feedback.isCanceled()


def _optional_number(name, description, help_text, minimum=None, maximum=None, integer=False):
    parameter = QgsProcessingParameterNumber(name, description, INTEGER if integer else DOUBLE, None, True)
    if minimum is not None:
        parameter.setMinimum(minimum)
    if maximum is not None:
        parameter.setMaximum(maximum)
    parameter.setHelp(help_text)
    return parameter


class ShadeAlgorithm(QgsProcessingAlgorithm):
    style = GreyShadingStyle()   # kept alive for QGIS, which holds only a pointer

    def name(self):
        return "shade"

    def displayName(self):  # noqa: N802 (QGIS's names)
        return "Neural hillshade"

    def shortDescription(self):  # noqa: N802
        return "Swiss-style relief shading of a DEM with a neural network."

    def shortHelpString(self):  # noqa: N802
        return HELP

    def tags(self):
        return ["hillshade", "relief", "shading", "shaded relief", "terrain", "dem", "neural network",
                "swiss", "cartography"]

    def icon(self):
        return QIcon(ICON)

    def createInstance(self):  # noqa: N802
        return ShadeAlgorithm()

    def initAlgorithm(self, config=None):  # noqa: N802
        self.models = shipped_models()
        self.addParameter(QgsProcessingParameterRasterLayer("INPUT", "Elevation model (DEM)"))
        # optional, so that qgis_process applies the default of band 1 when BAND is not given
        self.addParameter(QgsProcessingParameterBand("BAND", "Band", 1, "INPUT", optional=True))
        model = QgsProcessingParameterEnum("MODEL", "Model", list(self.models), False,
                                           next(iter(self.models), None), False, True)
        model.setHelp("A shipped model, by name.")
        self.addParameter(model)
        self.addParameter(QgsProcessingParameterFile(
            "MODEL_FILE", "Custom model file (.onnx), instead of the model above", extension="onnx",
            optional=True))
        self.addParameter(_optional_number("AZIMUTH", "Light azimuth, degrees clockwise from north [empty: the "
                                           "model's, 315 = upper left]", "Direction the light comes from.", 0, 360))
        self.addParameter(_optional_number("K_MIN", "K min: relative elevation of the lowest point, 0-1 "
                                           "[empty: the model's]", "Raise for high terrain without lowland.", 0, 1))
        self.addParameter(_optional_number("K_MAX", "K max: relative elevation of the highest point, 0-1 "
                                           "[empty: the model's; 0.2 softens lowlands]",
                                           "Lower for lowlands and rounded hills.", 0, 1))
        self.addParameter(_optional_number("Z_MIN", "Z min: elevation mapped to K min [empty: the DEM's lowest]",
                                           "Same value for adjacent DEMs so their shadings match."))
        self.addParameter(_optional_number("Z_MAX", "Z max: elevation mapped to K max [empty: the DEM's "
                                           "highest]", "Same value for adjacent DEMs so their shadings match."))
        self.addParameter(_optional_number("CELL_SIZE", "Cell size in metres [empty: the DEM's own]",
                                           "Coarser cells generalise the shading."))
        for parameter in (
                QgsProcessingParameterNumber("BLEND", "Blending width between tiles, cells", INTEGER, 20, False, 0),
                _optional_number("TILE_SIZE", "Tile size, input cells (multiple of 32) [empty: large tiles]",
                                 "256 reproduces the paper's tiling.", 32, None, integer=True),
                QgsProcessingParameterEnum("PRECISION", "Precision", list(PRECISIONS), False, "auto", False,
                                           True)):
            parameter.setFlags(parameter.flags() | ADVANCED)
            self.addParameter(parameter)
        self.addParameter(QgsProcessingParameterRasterDestination("OUTPUT", "Neural hillshade"))

    def _model_path(self, parameters, context):
        custom = self.parameterAsFile(parameters, "MODEL_FILE", context)
        if custom:
            return custom
        if not self.models:
            raise QgsProcessingException("No model is installed in the plugin's models folder; choose a "
                                         "custom model file.")
        return self.models[self.parameterAsEnumString(parameters, "MODEL", context)]

    def _number(self, parameters, name, context, integer=False):
        if parameters.get(name) in (None, ""):   # also QGIS's NULL, which equals None
            return None
        read = self.parameterAsInt if integer else self.parameterAsDouble
        return read(parameters, name, context)

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        layer = self.parameterAsRasterLayer(parameters, "INPUT", context)
        if layer is None:
            raise QgsProcessingException(f"The input {parameters.get('INPUT')} cannot be read as a raster. "
                                         "Choose a DEM in a format GDAL reads, such as GeoTIFF.")
        if layer.providerType() != "gdal":
            raise QgsProcessingException(f"The layer {layer.name()} is not a file raster (provider "
                                         f"{layer.providerType()}); save it as a GeoTIFF first.")
        output = self.parameterAsOutputLayer(parameters, "OUTPUT", context)
        options = ShadeOptions(
            band=self._number(parameters, "BAND", context, integer=True) or 1,
            azimuth=self._number(parameters, "AZIMUTH", context),
            k_min=self._number(parameters, "K_MIN", context), k_max=self._number(parameters, "K_MAX", context),
            z_min=self._number(parameters, "Z_MIN", context), z_max=self._number(parameters, "Z_MAX", context),
            cell_size=self._number(parameters, "CELL_SIZE", context),
            blend=self.parameterAsInt(parameters, "BLEND", context),
            tile_size=self._number(parameters, "TILE_SIZE", context, integer=True),
            precision=self.parameterAsEnumString(parameters, "PRECISION", context))
        try:
            result = shade_dem(layer.source(), output, self._model_path(parameters, context), options,
                               FeedbackReport(feedback))
        except ShadingError as error:
            raise QgsProcessingException(str(error)) from error
        except Cancelled:
            raise QgsProcessingException("Cancelled: no output was written.")
        if context.willLoadLayerOnCompletion(output):
            context.layerToLoadOnCompletionDetails(output).setPostProcessor(self.style)
        return {"OUTPUT": result.path}
