"""The Processing algorithm "Neural hillshade": a thin adapter from parameters to core.shade_dem."""
import os

from qgis.core import (Qgis, QgsContrastEnhancement, QgsProcessing, QgsProcessingAlgorithm,
                       QgsProcessingException, QgsProcessingLayerPostProcessorInterface,
                       QgsProcessingParameterBand, QgsProcessingParameterBoolean,
                       QgsProcessingParameterDefinition, QgsProcessingParameterEnum,
                       QgsProcessingParameterExtent, QgsProcessingParameterFeatureSource,
                       QgsProcessingParameterFile, QgsProcessingParameterNumber,
                       QgsProcessingParameterRasterDestination, QgsProcessingParameterRasterLayer,
                       QgsSingleBandGrayRenderer)
from qgis.PyQt.QtGui import QIcon, QPainter

from .core import (PARAMETERS, Cancelled, Report, ShadeOptions, ShadingError, choose_model,
                   shade_dem, shipped_models)

ICON = os.path.join(os.path.dirname(__file__), "icon.png")

# QGIS 3.36 moved these enums to Qgis and QGIS 4 drops the old names: take whichever this QGIS has
if hasattr(Qgis, "ProcessingNumberParameterType"):
    INTEGER, DOUBLE = Qgis.ProcessingNumberParameterType.Integer, Qgis.ProcessingNumberParameterType.Double
    ADVANCED = Qgis.ProcessingParameterFlag.Advanced
else:
    INTEGER, DOUBLE = QgsProcessingParameterNumber.Type.Integer, QgsProcessingParameterNumber.Type.Double
    ADVANCED = QgsProcessingParameterDefinition.Flag.FlagAdvanced
POLYGONS = (Qgis.ProcessingSourceType.VectorPolygon if hasattr(Qgis, "ProcessingSourceType")
            else QgsProcessing.SourceType.TypeVectorPolygon)
# formats whose file (and layer name) the core's OGR reads as they are; any other layer (a memory
# layer, a web service, a selection) is first written to a temporary GeoPackage
WATER_FORMATS = ["gpkg", "shp"]

# the algorithm's parameters, from the core's table, in its order: labels and help as QGIS shows them
# (the help as the label's tooltip; the help panel lists the same texts)
ALGORITHM_PARAMETERS = [parameter for parameter in PARAMETERS if parameter.processing]

NEURAL_SHADING = ("Jenny, B., Heitzler, M., Singh, D., Farmakis-Serebryakova, M., Liu, J. C. and Hurni, L. (2021), "
                  "Cartographic Relief Shading with Neural Networks, IEEE TVCG 27(2).")


def algorithm_help(introduction, parameters, methods):
    """The help panel: what the algorithm draws, each parameter's help under its label, the methods."""
    return "\n".join((
        f"<p>{introduction}</p>",
        "<h3>Parameters</h3>",
        "<dl>",
        *(f"<dt>{p.label}{', advanced' if p.group == 'advanced' else ''}</dt><dd>{p.help}</dd>" for p in parameters),
        "</dl>",
        f"<p>Method: {' '.join(methods)}</p>"))


HELP = algorithm_help(
    "Draws a relief shading in the manner of Swiss manual relief: a neural network trained on hand-drawn shading "
    "generalises the terrain, turns the light locally to model each landform and gives high mountains more "
    "contrast than lowlands. The result is a grey image on the grid of the elevation model, ready to multiply "
    "over a map.", ALGORITHM_PARAMETERS, [NEURAL_SHADING])


def grey_shading(layer):
    """The renderer of a shading layer: plain grey, 1 darkest to 255 white (0, no data, transparent)."""
    renderer = QgsSingleBandGrayRenderer(layer.dataProvider(), 1)
    stretch = QgsContrastEnhancement(layer.dataProvider().dataType(1))
    stretch.setContrastEnhancementAlgorithm(
        QgsContrastEnhancement.ContrastEnhancementAlgorithm.StretchToMinimumMaximum)
    stretch.setMinimumValue(1)
    stretch.setMaximumValue(255)
    renderer.setContrastEnhancement(stretch)
    return renderer


def style_as_shading(layer):
    """Shows a shading layer plain grey, multiplied over the layers beneath it."""
    layer.setRenderer(grey_shading(layer))
    layer.setBlendMode(QPainter.CompositionMode.CompositionMode_Multiply)
    layer.triggerRepaint()


class GreyShadingStyle(QgsProcessingLayerPostProcessorInterface):
    """Shows the result as a plain grey shading, multiplied over the layers beneath it."""

    def postProcessLayer(self, layer, context, feedback):  # noqa: N802 (QGIS's name)
        style_as_shading(layer)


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


def _number(parameter):
    """A number field: optional (empty) where the core chooses the value, else holding the default; an
    empty field that stands for a value that shades as it does (`shown`) shows it."""
    name, optional = parameter.processing_name, parameter.default is None
    definition = QgsProcessingParameterNumber(name, parameter.label, DOUBLE if parameter.kind == "number" else INTEGER,
                                              parameter.default, optional)
    if parameter.minimum is not None:
        definition.setMinimum(parameter.minimum)
    if parameter.maximum is not None:
        definition.setMaximum(parameter.maximum)
    if parameter.shown is not None:
        definition.setGuiDefaultValueOverride(parameter.shown)   # the dialog shows it, not "Not set"
        definition.setMetadata({"widget_wrapper": {"decimals": parameter.decimals}})   # 315.0, not 315.000000
    return definition


def _definition(parameter, models):
    """The QGIS parameter of a parameter of the core's table."""
    name, label = parameter.processing_name, parameter.label
    if parameter.kind in ("number", "integer"):
        return _number(parameter)
    if parameter.kind == "band":   # optional, so that qgis_process applies the default band when BAND is not given
        return QgsProcessingParameterBand(name, label, parameter.default, "INPUT", optional=True)
    if parameter.kind in ("model", "choice"):
        options = list(models) if parameter.kind == "model" else list(parameter.choices)
        default = next(iter(models), None) if parameter.kind == "model" else parameter.default
        return QgsProcessingParameterEnum(name, label, options, False, default, False, True)
    makers = {"raster": lambda: QgsProcessingParameterRasterLayer(name, label),
              "file": lambda: QgsProcessingParameterFile(name, label, extension="onnx", optional=True),
              "polygons": lambda: QgsProcessingParameterFeatureSource(name, label, [POLYGONS], optional=True),
              "flag": lambda: QgsProcessingParameterBoolean(name, label, parameter.default),
              "extent": lambda: QgsProcessingParameterExtent(name, label, optional=True),
              "destination": lambda: QgsProcessingParameterRasterDestination(name, label)}
    return makers[parameter.kind]()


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

    def table(self):
        """The entries of the core's table that are this algorithm's parameters, in the dialog's order."""
        return ALGORITHM_PARAMETERS

    def definition(self, parameter):
        """The QGIS parameter of an entry of the table."""
        return _definition(parameter, self.models)

    def initAlgorithm(self, config=None):  # noqa: N802
        self.models = shipped_models()
        for parameter in self.table():
            definition = self.definition(parameter)
            definition.setHelp(parameter.help)
            if parameter.group == "advanced":
                definition.setFlags(definition.flags() | ADVANCED)
            self.addParameter(definition)

    def checkParameterValues(self, parameters, context):  # noqa: N802
        # NULL (a script's qgis.core.NULL, an empty attribute) means not set, as a value left out does; QGIS
        # 3.22 reads it as 0, below the minimum of CONTRAST and MAP_SCALE, and as no choice of MODEL
        given = {name: value for name, value in parameters.items() if value not in (None,)}   # NULL == None
        return super().checkParameterValues(given, context)

    def _water(self, parameters, context, feedback):
        """(file, layer name or None) of the water polygons that OGR reads, or (None, None)."""
        if parameters.get("WATER") in (None, ""):
            return None, None
        path, layer_name = self.parameterAsCompatibleSourceLayerPathAndLayerName(
            parameters, "WATER", context, WATER_FORMATS, "gpkg", feedback)
        if not path:
            raise QgsProcessingException(f"The water layer {parameters['WATER']} cannot be read as polygons.")
        return path, layer_name or None

    def _extent(self, parameters, context, layer):
        """The EXTENT in the DEM's CRS as (x min, y min, x max, y max), or None for the whole DEM."""
        if parameters.get("EXTENT") in (None, ""):
            return None
        rectangle = self.parameterAsExtent(parameters, "EXTENT", context, layer.crs())
        if rectangle.isNull():
            return None
        return (rectangle.xMinimum(), rectangle.yMinimum(), rectangle.xMaximum(), rectangle.yMaximum())

    def _number(self, parameters, name, context, integer=False):
        if parameters.get(name) in (None, ""):   # also QGIS's NULL, which equals None
            return None
        read = self.parameterAsInt if integer else self.parameterAsDouble
        return read(parameters, name, context)

    def _value(self, parameter, parameters, context, layer):
        """The core's value of a parameter of the table (None: left out)."""
        name = parameter.processing_name
        if parameter.kind in ("band", "number", "integer"):
            return self._number(parameters, name, context, integer=parameter.kind != "number")
        if parameter.kind == "choice":
            return self.parameterAsEnumString(parameters, name, context)
        if parameter.kind == "flag":
            return self.parameterAsBoolean(parameters, name, context)
        if parameter.kind == "extent":
            return self._extent(parameters, context, layer)
        raise ValueError(f"no reading for the parameter {name} of kind {parameter.kind}")

    def _options(self, parameters, context, layer, feedback):
        water, water_layer = self._water(parameters, context, feedback)
        values = {"water": water, "water_layer": water_layer}
        for parameter in ALGORITHM_PARAMETERS:
            if parameter.option and parameter.name not in values:
                value = self._value(parameter, parameters, context, layer)
                values[parameter.name] = parameter.default if value is None else value
        return ShadeOptions(**values)

    def _model(self, parameters, context, options, report):
        name = None if parameters.get("MODEL") in (None, "") else \
            self.parameterAsEnumString(parameters, "MODEL", context)   # absent or NULL: the scale chooses
        return choose_model(self.models, name, self.parameterAsFile(parameters, "MODEL_FILE", context) or None,
                            options.map_scale, report)

    def file_raster(self, parameters, name, context, what="The input", choose="a DEM"):
        """The layer of a raster parameter, read by GDAL from its file."""
        layer = self.parameterAsRasterLayer(parameters, name, context)
        if layer is None:
            raise QgsProcessingException(f"{what} {parameters.get(name)} cannot be read as a raster. "
                                         f"Choose {choose} in a format GDAL reads, such as GeoTIFF.")
        if layer.providerType() != "gdal":
            raise QgsProcessingException(f"The layer {layer.name()} is not a file raster (provider "
                                         f"{layer.providerType()}); save it as a GeoTIFF first.")
        return layer

    def run_core(self, layer, output, parameters, context, options, report):
        """The core's run."""
        return shade_dem(layer.source(), output, self._model(parameters, context, options, report), options, report)

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        layer = self.file_raster(parameters, "INPUT", context)
        output = self.parameterAsOutputLayer(parameters, "OUTPUT", context)
        options, report = self._options(parameters, context, layer, feedback), FeedbackReport(feedback)
        try:
            result = self.run_core(layer, output, parameters, context, options, report)
        except ShadingError as error:
            raise QgsProcessingException(str(error)) from error
        except Cancelled:
            raise QgsProcessingException("Cancelled: no output was written.")
        if context.willLoadLayerOnCompletion(output):
            context.layerToLoadOnCompletionDetails(output).setPostProcessor(self.style)
        return {"OUTPUT": result.path}
