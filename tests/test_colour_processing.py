"""The colour relief inside QGIS: registered beside the shading with its help, opened as a colour image,
progress and cancel."""
import os

import numpy as np
import pytest
from qgis.core import QgsApplication, QgsProcessingContext, QgsProcessingException, QgsProcessingFeedback, QgsProject
from qgis.PyQt.QtGui import QPainter

from processing_run import run
from rasters import ROOT
from relief_shading_plugin.core import shipped_colour_tables

DHM25 = os.path.join(ROOT, "training", "data", "dem_dhm25_25m.tif")


def test_registered_beside_the_shading_with_every_parameter_of_it_and_its_help(provider):
    registry = QgsApplication.processingRegistry()
    algorithm, shading = (registry.algorithmById(f"neuralhillshade:{name}") for name in ("colour", "shade"))
    assert algorithm.displayName() == "Swiss-style colour relief"
    names = [parameter.name() for parameter in algorithm.parameterDefinitions()]
    assert names[:3] == ["INPUT", "SHADING", "COLOURS"] and names[3:] == [
        parameter.name() for parameter in shading.parameterDefinitions()][1:]
    text = algorithm.shortHelpString()
    assert all(f'"{name}"' in text for name in shipped_colour_tables()) and "Jenny, B. and Hurni, L. (2006)" in text
    for parameter in algorithm.parameterDefinitions():
        assert len(parameter.help()) > 20 and parameter.help() in text
    assert "bottom of the colour table" in algorithm.parameterDefinition("Z_MIN").help()


def test_opens_as_a_colour_image_in_normal_mode(provider, tmp_path, monkeypatch):
    import processing
    from processing.gui import Postprocessing
    monkeypatch.setattr(Postprocessing, "iface", None, raising=False)   # as test_processing.py says why
    output = str(tmp_path / "relief.tif")
    context = QgsProcessingContext()
    context.setProject(QgsProject.instance())
    processing.runAndLoadResults("neuralhillshade:colour", {"INPUT": DHM25, "MODEL": "analytic_lambert",
                                                            "OUTPUT": output}, context=context)
    layer = next(layer for layer in QgsProject.instance().mapLayers().values() if layer.source() == output)
    assert layer.renderer().type() == "multibandcolor" and layer.renderer().alphaBand() == 4
    assert layer.blendMode() == QPainter.CompositionMode.CompositionMode_SourceOver
    block = layer.renderer().block(1, layer.extent(), 350, 240)   # what the map draws: the file's colours
    pixels = np.array([[block.color(row, col) for col in range(0, 350, 7)] for row in range(0, 240, 7)], np.uint32)
    red, blue = (pixels >> 16) & 255, pixels & 255
    assert (red != blue).any() and ((pixels >> 24) == 255).all()
    QgsProject.instance().removeMapLayer(layer.id())


def test_progress_and_cancel(provider, tmp_path):
    feedback = QgsProcessingFeedback()
    seen = []
    feedback.progressChanged.connect(lambda value: (seen.append(value), feedback.cancel()))
    with pytest.raises(QgsProcessingException, match="Cancelled: no output was written"):
        run({"INPUT": DHM25, "TILE_SIZE": 256, "OUTPUT": str(tmp_path / "relief.tif")}, feedback, "colour")
    assert seen and seen[0] < 100 and os.listdir(tmp_path) == []


def test_a_graphical_model_that_shades_then_colours_gives_the_one_runs_colours(provider, tmp_path):
    """A model made in the Graphical Modeler, as a cartographer chains the two: the DEM shaded at 10 m
    cells, its shading coloured in swiss; saved, opened again and run, it gives the colours of one colour
    run with the same parameters, on its grid."""
    from qgis.core import (QgsProcessingModelAlgorithm, QgsProcessingModelChildAlgorithm,
                           QgsProcessingModelChildParameterSource, QgsProcessingModelOutput,
                           QgsProcessingModelParameter, QgsProcessingParameterRasterLayer)
    from osgeo import gdal
    from processing_run import model_output
    import processing
    gdal.UseExceptions()
    static = lambda value: [QgsProcessingModelChildParameterSource.fromStaticValue(value)]
    model = QgsProcessingModelAlgorithm("Shade, then colour", "tests")
    dem = QgsProcessingParameterRasterLayer("dem", "DEM")
    model.addModelParameter(dem, QgsProcessingModelParameter("dem"))
    shade, colour = QgsProcessingModelChildAlgorithm("neuralhillshade:shade"), \
        QgsProcessingModelChildAlgorithm("neuralhillshade:colour")
    shade.setChildId("shade")
    colour.setChildId("colour")
    for child in (shade, colour):
        child.addParameterSources("INPUT", [QgsProcessingModelChildParameterSource.fromModelParameter("dem")])
        child.addParameterSources("CELL_SIZE", static(10))
    colour.addParameterSources("SHADING", [QgsProcessingModelChildParameterSource.fromChildOutput("shade", "OUTPUT")])
    colour.addParameterSources("COLOURS", static("swiss"))
    output = QgsProcessingModelOutput("relief", "Colour relief")
    output.setChildId("colour")
    output.setChildOutputName("OUTPUT")
    colour.setModelOutputs({"relief": output})
    model.addChildAlgorithm(shade)
    model.addChildAlgorithm(colour)
    path = str(tmp_path / "shade_then_colour.model3")
    assert model.toFile(path)
    loaded = QgsProcessingModelAlgorithm()
    assert loaded.fromFile(path)
    relief, alone = str(tmp_path / "relief.tif"), str(tmp_path / "alone.tif")
    name = model_output(loaded, "relief")
    assert processing.run(loaded, {"dem": DHM25, name: relief})[name] == relief
    run({"INPUT": DHM25, "CELL_SIZE": 10, "COLOURS": "swiss", "OUTPUT": alone}, algorithm="colour")
    chained, one_run = (gdal.Open(p).ReadAsArray() for p in (relief, alone))
    assert chained.shape == one_run.shape and chained.shape[0] == 4
    # a shading given is coloured at the DEM warped onto its grid, which GDAL's warp interpolates a hair
    # apart from a run's resampling: a level at most, in a few cells
    off = np.abs(chained.astype(int) - one_run)
    assert off.max() <= 1 and (off > 0).mean() < 1e-3 and np.array_equal(chained[3], one_run[3])
    assert gdal.Open(relief).GetGeoTransform() == gdal.Open(alone).GetGeoTransform()
