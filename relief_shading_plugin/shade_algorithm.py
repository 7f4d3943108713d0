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

from .core import Cancelled, Report, ShadeOptions, ShadingError, shade_dem
from .core.model import DEVICES, PRECISIONS, model_for_map_scale, shipped_models
from .core.tone import LIMITS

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

# the light every shipped network was trained with (upper left, the cartographic convention); the
# Toolbox shows it for AZIMUTH, while an AZIMUTH left out or NULL takes the light of the model itself
CARTOGRAPHIC_LIGHT = 315

# Each parameter's label, short as in QGIS's own dialogs (with QGIS's " [optional]" at most 50
# characters), and its help in a cartographer's words: QGIS shows the help as the label's tooltip, and
# the help panel lists the same texts. Each text is one line, as QGIS makes a paragraph of every line.
PARAMETERS = (
    ("INPUT", "Elevation layer",
     "The elevation model (DEM) to shade: any raster GDAL reads, in a projected or geographic CRS. Holes "
     "(nodata) are filled for shading and stay empty in the result."),
    ("BAND", "Band number", "The band of the elevation layer that holds the elevations."),
    ("MODEL", "Shading model",
     "The network that shades. The shipped network learnt from swisstopo's hand-drawn 1:100,000 relief; "
     "\"analytic_lambert\" is a plain Lambert shading, not a network."),
    ("MODEL_FILE", "Custom model file (.onnx)",
     "A model of your own instead of the shading model above, e.g. one trained with make train on "
     "your own manual relief."),
    ("AZIMUTH", "Azimuth of the light",
     f"Where the light comes from, in degrees clockwise from north. {CARTOGRAPHIC_LIGHT} lights from the "
     "upper left, the cartographic convention and the light the shipped networks were trained with; "
     "left empty, the light a model was trained with. The elevation model is turned, shaded and turned "
     "back, so the network keeps its style for any direction; 135 lights from the lower right, which "
     "makes relief look inverted to most readers."),
    ("K_MIN", "Lowest relative elevation K min (0-1)",
     "The network gives high terrain more contrast than low terrain, judging height on a scale from 0 to "
     "1; K min and K max are where the lowest and the highest point of the elevation model lie on it. "
     "Empty: chosen from the terrain, so that the network sees its slopes as steep as they are. Metres "
     "become K at the rate of the network's training relief (for the shipped network about 1,500 m for K 0 "
     "to 1 on 10 m cells), times the training cell size over yours, with the relief exaggerated by the "
     "cube root of the cell ratio for coarser cells (x1.44 on 30 m cells, x2.1 on 90 m); K starts at the "
     "elevation above sea level, lowered just enough for the highest point to stay at 1. Lowlands thus "
     "shade softly, high mountains keep their craggy contrast, and separate sheets of one elevation model "
     "match. The log says which range was chosen and why. Set K min to start the range there instead "
     "(e.g. 0.3 for high terrain without lowland)."),
    ("K_MAX", "Highest relative elevation K max (0-1)",
     "Where the highest point lies on the 0-1 scale of K min. Empty: chosen from the terrain, as K min; "
     "given alone, the chosen range ends there. Set K min and K max both to take full control, as in the "
     "paper: at K 0 to 0.2 the network treats the terrain as low, rounded country and shades it with "
     "gentle transitions instead of craggy alpine contrast."),
    ("Z_MIN", "Elevation mapped to K min (Z min)",
     "Empty: the lowest elevation of the layer. Give both Z min and Z max, or neither. Shade adjacent "
     "elevation models with the same Z min, Z max, K min and K max so that their tones match."),
    ("Z_MAX", "Elevation mapped to K max (Z max)", "Empty: the highest elevation of the layer."),
    ("CELL_SIZE", "Cell size (metres)",
     "Resamples the elevation model to cells of this size before shading; the result has these cells. "
     "Coarser cells remove small landforms: the network then generalises as for a smaller map scale (e.g. "
     "25 m for 1:250,000, or give the map scale below). Empty: the layer's own cells (geographic layers "
     "are resampled to cells square on the ground). At most 4 times finer than the layer's own cells (finer cells add no terrain, only "
     "work); stay within 10 times the network's training cell size."),
    ("MAP_SCALE", "Map scale (denominator, e.g. 250000)",
     "The scale of the map the shading is for, e.g. 250000 for 1:250,000. With the cell size empty, it "
     "sets the cells to 0.1 mm on the map (25 m at 1:250,000, never finer than the layer's own cells), so "
     "the network generalises for that scale; the log says which cells it chose. From qgis_process or a "
     "script without MODEL, it also picks the shipped network trained on the cells nearest that scale; "
     "a shading model chosen in the dialog stays, and the log says when another shipped network fits the "
     "scale better."),
    ("AERIAL_PERSPECTIVE", "Aerial perspective (-1 to 1)",
     "Contrast that changes with elevation, as distance softens a view from above: above 0 peaks and "
     "ridges stay crisp while valleys recede into soft grey; below 0 the reverse, lowlands crisp and "
     "summits faded. Empty or 0: as the network shades."),
    ("CONTRAST", "Contrast (0.1-10)",
     "Stretches the shading around the grey of flat land, so lakes and plains keep their tone while "
     "slopes grow darker and lighter (above 1) or fade towards it (below 1). Empty or 1: unchanged."),
    ("BRIGHTNESS", "Brightness (-1 to 1)",
     "Lightens (above 0) or darkens (below 0) the middle tones along a curve, keeping the darkest shadows "
     "and pure white where they are. Empty or 0: unchanged."),
    ("FLAT_DETAIL", "Detail on flat land (0-1)",
     "Brings out small landforms of lowlands, terraces, dunes, levees and old river beds, which the "
     "network smooths away: blends in that much of a plain analytic shading, on gentle slopes only, "
     "fading out smoothly as slopes steepen, so mountains keep the network's generalised look. "
     "Empty or 0: none."),
    ("WATER", "Lakes and sea (polygons)",
     "Polygons of lakes and sea, in any CRS: their surface comes out as one even tone (the grey the "
     "network gives flat land) instead of the ripples of the elevation model's noise, or transparent, "
     "as chosen below. Any polygon layer (selected features only where ticked); from the shell a file, "
     "with |layername=lakes for one layer of a GeoPackage."),
    ("WATER_NODATA", "Water as no data (transparent)",
     "Ticked (true): the water polygons come out as no data, so the map's own water colour shows through "
     "the shading. Not ticked (false, the default): water comes out as one even tone."),
    ("EXTENT", "Shade only this extent (preview)",
     "Shades only the cells of the elevation model inside this extent, in any CRS, to try the settings "
     "on a small area first: its cells come out exactly as in a shading of the whole layer, so the "
     "result is also a clean piece of it. The result covers just these cells. Empty: the whole layer."),
    ("BLEND", "Tile blending width (cells)",
     "The network shades tile by tile; this is the width of the seam where neighbouring tiles cross-fade."),
    ("TILE_SIZE", "Tile size (cells)",
     "Input cells of each tile, a multiple of 32. Empty: large tiles of 768 to 1280 cells, the size that "
     "wastes the fewest cells on this layer (fastest). The model's own size (256) reproduces the tiling "
     "of the paper."),
    ("PRECISION", "Precision",
     "\"auto\" runs a model's int8 version (MODEL.int8.onnx beside it) where there is one and the "
     "processor has int8 dot-product instructions; \"float\" always the full-precision model. The shipped "
     "networks have no int8 version: quantised, they stray too far from the float shading."),
    ("DEVICE", "Device",
     "Where the network runs: \"gpu\" on the graphics card (NVIDIA with onnxruntime-gpu, DirectX 12 "
     "with onnxruntime-directml, Apple's with Core ML; if this onnxruntime offers none, the run stops and "
     "says which package brings one), \"cpu\" on the processor, \"auto\" on the graphics card where "
     "onnxruntime offers one, else on the processor."),
    ("OUTPUT", "Neural hillshade",
     "An 8-bit GeoTIFF on the grid and in the CRS of the elevation model: 1 darkest, 255 white, 0 no data. "
     "It opens grey and transparent where there is no data, in Multiply blend mode: put it above your map "
     "layers."),
)
LABELS = {name: label for name, label, _ in PARAMETERS}
HELPS = {name: text for name, _, text in PARAMETERS}
ADVANCED_PARAMETERS = ("BLEND", "TILE_SIZE", "PRECISION", "DEVICE")

HELP = "\n".join((
    "<p>Draws a relief shading in the manner of Swiss manual relief: a neural network trained on "
    "hand-drawn shading generalises the terrain, turns the light locally to model each landform and gives "
    "high mountains more contrast than lowlands. The result is a grey image on the grid of the elevation "
    "model, ready to multiply over a map.</p>",
    "<h3>Parameters</h3>",
    "<dl>",
    *(f"<dt>{label}{', advanced' if name in ADVANCED_PARAMETERS else ''}</dt><dd>{text}</dd>"
      for name, label, text in PARAMETERS),
    "</dl>",
    "<p>Method: Jenny, B., Heitzler, M., Singh, D., Farmakis-Serebryakova, M., Liu, J. C. and Hurni, L. "
    "(2021), Cartographic Relief Shading with Neural Networks, IEEE TVCG 27(2).</p>"))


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


def _optional_number(name, minimum=None, maximum=None, integer=False):
    parameter = QgsProcessingParameterNumber(name, LABELS[name], INTEGER if integer else DOUBLE, None, True)
    if minimum is not None:
        parameter.setMinimum(minimum)
    if maximum is not None:
        parameter.setMaximum(maximum)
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
        azimuth = _optional_number("AZIMUTH", 0, 360)
        azimuth.setGuiDefaultValueOverride(CARTOGRAPHIC_LIGHT)   # the dialog shows 315, not "Not set"
        azimuth.setMetadata({"widget_wrapper": {"decimals": 1}})   # 315.0, not 315.000000
        for parameter in (
                QgsProcessingParameterRasterLayer("INPUT", LABELS["INPUT"]),
                # optional, so that qgis_process applies the default of band 1 when BAND is not given
                QgsProcessingParameterBand("BAND", LABELS["BAND"], 1, "INPUT", optional=True),
                QgsProcessingParameterEnum("MODEL", LABELS["MODEL"], list(self.models), False,
                                           next(iter(self.models), None), False, True),
                QgsProcessingParameterFile("MODEL_FILE", LABELS["MODEL_FILE"], extension="onnx", optional=True),
                azimuth,
                _optional_number("K_MIN", 0, 1),
                _optional_number("K_MAX", 0, 1),
                _optional_number("Z_MIN"),
                _optional_number("Z_MAX"),
                _optional_number("CELL_SIZE"),
                _optional_number("MAP_SCALE", 1000),
                *(_optional_number(name.upper(), *LIMITS[name]) for name in LIMITS),
                QgsProcessingParameterFeatureSource("WATER", LABELS["WATER"], [POLYGONS], optional=True),
                QgsProcessingParameterBoolean("WATER_NODATA", LABELS["WATER_NODATA"], False),
                QgsProcessingParameterExtent("EXTENT", LABELS["EXTENT"], optional=True),
                QgsProcessingParameterNumber("BLEND", LABELS["BLEND"], INTEGER, 20, False, 0),
                _optional_number("TILE_SIZE", 32, integer=True),
                QgsProcessingParameterEnum("PRECISION", LABELS["PRECISION"], list(PRECISIONS), False, "auto",
                                           False, True),
                QgsProcessingParameterEnum("DEVICE", LABELS["DEVICE"], list(DEVICES), False, "auto", False, True),
                QgsProcessingParameterRasterDestination("OUTPUT", LABELS["OUTPUT"])):
            parameter.setHelp(HELPS[parameter.name()])
            if parameter.name() in ADVANCED_PARAMETERS:
                parameter.setFlags(parameter.flags() | ADVANCED)
            self.addParameter(parameter)

    def checkParameterValues(self, parameters, context):  # noqa: N802
        # NULL (a script's qgis.core.NULL, an empty attribute) means not set, as a value left out does; QGIS
        # 3.22 reads it as 0, below the minimum of CONTRAST and MAP_SCALE, and as no choice of MODEL
        given = {name: value for name, value in parameters.items() if value not in (None,)}   # NULL == None
        return super().checkParameterValues(given, context)

    def _model_path(self, parameters, context, map_scale, feedback):
        custom = self.parameterAsFile(parameters, "MODEL_FILE", context)
        if custom:
            return custom
        if not self.models:
            raise QgsProcessingException("No model is installed in the plugin's models folder; choose a "
                                         "custom model file.")
        fitting = model_for_map_scale(self.models, map_scale) if map_scale is not None else None
        fitting_name = fitting and os.path.basename(fitting)[:-len(".onnx")]
        if fitting and parameters.get("MODEL") in (None, ""):   # absent or NULL: the scale chooses
            feedback.pushInfo(f"MODEL left out: for MAP_SCALE 1:{map_scale:,.0f}, the shipped network trained on "
                              f"the cells nearest that scale, {fitting_name}.")
            return fitting
        name = self.parameterAsEnumString(parameters, "MODEL", context)
        if fitting and fitting_name != name and name != "analytic_lambert":   # the dialog always names a model
            feedback.pushInfo(f"For MAP_SCALE 1:{map_scale:,.0f} the shipped network {fitting_name}, trained on the "
                              "cells nearest that scale, fits better: choose it as the shading model.")
        return self.models[name]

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

    def processAlgorithm(self, parameters, context, feedback):  # noqa: N802
        layer = self.parameterAsRasterLayer(parameters, "INPUT", context)
        if layer is None:
            raise QgsProcessingException(f"The input {parameters.get('INPUT')} cannot be read as a raster. "
                                         "Choose a DEM in a format GDAL reads, such as GeoTIFF.")
        if layer.providerType() != "gdal":
            raise QgsProcessingException(f"The layer {layer.name()} is not a file raster (provider "
                                         f"{layer.providerType()}); save it as a GeoTIFF first.")
        output = self.parameterAsOutputLayer(parameters, "OUTPUT", context)
        water, water_layer = self._water(parameters, context, feedback)
        map_scale = self._number(parameters, "MAP_SCALE", context)
        options = ShadeOptions(
            band=self._number(parameters, "BAND", context, integer=True) or 1,
            azimuth=self._number(parameters, "AZIMUTH", context),
            k_min=self._number(parameters, "K_MIN", context), k_max=self._number(parameters, "K_MAX", context),
            z_min=self._number(parameters, "Z_MIN", context), z_max=self._number(parameters, "Z_MAX", context),
            cell_size=self._number(parameters, "CELL_SIZE", context),
            blend=self.parameterAsInt(parameters, "BLEND", context),
            tile_size=self._number(parameters, "TILE_SIZE", context, integer=True),
            precision=self.parameterAsEnumString(parameters, "PRECISION", context),
            aerial_perspective=self._number(parameters, "AERIAL_PERSPECTIVE", context),
            contrast=self._number(parameters, "CONTRAST", context),
            brightness=self._number(parameters, "BRIGHTNESS", context),
            flat_detail=self._number(parameters, "FLAT_DETAIL", context),
            water=water, water_layer=water_layer,
            water_nodata=self.parameterAsBoolean(parameters, "WATER_NODATA", context),
            extent=self._extent(parameters, context, layer), map_scale=map_scale,
            device=self.parameterAsEnumString(parameters, "DEVICE", context))
        try:
            model = self._model_path(parameters, context, map_scale, feedback)
            result = shade_dem(layer.source(), output, model, options, FeedbackReport(feedback))
        except ShadingError as error:
            raise QgsProcessingException(str(error)) from error
        except Cancelled:
            raise QgsProcessingException("Cancelled: no output was written.")
        if context.willLoadLayerOnCompletion(output):
            context.layerToLoadOnCompletionDetails(output).setPostProcessor(self.style)
        return {"OUTPUT": result.path}
