"""The live view's colour relief and its Z factor, in this process's QGIS (pytest-qgis): the dock built on
the stub interface and never shown, so that it schedules no view itself; each view is started by hand
and waited for. Plain Lambert shading on a piece of the San Gabriel Mountains, at the DEM's cells (the
canvas zoomed in past them): views of about 300 x 300 cells; the network where elevations in feet
must be taken as metres."""
import os
import time

import numpy as np
import pytest
from osgeo import gdal
from qgis.core import QgsApplication, QgsProject, QgsRasterLayer, QgsRectangle
from qgis.PyQt.QtGui import QPainter

from relief_shading_plugin.core import ShadeOptions, shade_dem, shipped_models

gdal.UseExceptions()

MODEL, NETWORK = "analytic_lambert", "neural_swisstopo_smr100"
PIXEL = 15.0   # metres of the canvas's pixels: half the DEM's cells, which the view keeps
NORMAL = QPainter.CompositionMode.CompositionMode_SourceOver
MULTIPLY = QPainter.CompositionMode.CompositionMode_Multiply


@pytest.fixture(scope="module")
def in_feet(piece, tmp_path_factory):
    """The piece with its elevations in international feet, its band naming no unit."""
    path = str(tmp_path_factory.mktemp("feet") / "piece_ft.tif")
    dataset = gdal.Translate(path, piece, outputType=gdal.GDT_Float32)
    band = dataset.GetRasterBand(1)
    band.WriteArray(band.ReadAsArray() / 0.3048)
    assert band.GetUnitType() == ""
    dataset = None
    return path


@pytest.fixture
def view(qgis_iface, qgis_parent, qgis_new_project, tmp_path, monkeypatch):
    from relief_shading_plugin import live_view
    qgis_parent.show()   # the canvas takes its size (its map settings' pixels) when first shown, and keeps it
    QgsApplication.processEvents()
    qgis_parent.hide()
    monkeypatch.setattr(live_view, "cache_folder", lambda: str(tmp_path / "cache"))   # not the profile's
    dock = live_view.LiveView(qgis_iface)
    dock.panel.model.setCurrentText(MODEL)
    yield dock
    QgsApplication.processEvents()   # what the views left queued runs while the dock is there (a test that failed)
    dock.close_session()
    QgsApplication.processEvents()


def show(view, path, name="DEM"):
    """The DEM at `path` added, chosen in the panel and shown in the middle of the canvas, 15 m a pixel."""
    layer = QgsRasterLayer(path, name, "gdal")
    QgsProject.instance().addMapLayer(layer)
    view.panel.dem.setLayer(layer)
    canvas = view.canvas
    canvas.setDestinationCrs(layer.crs())
    centre, size = layer.extent().center(), canvas.mapSettings().outputSize()
    half_width, half_height = size.width() * PIXEL / 2, size.height() * PIXEL / 2
    canvas.setExtent(QgsRectangle(centre.x() - half_width, centre.y() - half_height, centre.x() + half_width,
                                  centre.y() + half_height))
    return layer


def shade(view, seconds=120):
    """A view of what the canvas shows, waited for; its entry, or None where none started."""
    asked = view.count
    view.refresh()
    deadline = time.monotonic() + seconds
    while view.running is not None:
        assert time.monotonic() < deadline, "the view did not end"
        QgsApplication.processEvents()
        time.sleep(0.01)
    return view.views[-1] if view.count > asked else None


def bands(path):
    dataset = gdal.Open(path)
    return dataset.ReadAsArray(), dataset.GetGeoTransform()


def the_cores(dem, entry, view, folder, **colours):
    """The core's shading of the view's extent on its cells, with the panel's settings."""
    options = ShadeOptions(extent=entry["extent"], cell_size=entry["cell_size"], **view.panel.values())
    path = shade_dem(dem, str(folder / f"core_{entry['number']}.tif"), shipped_models()[MODEL], options,
                     **colours).path
    return bands(path)


def drawn_colours(layer):
    """(rows, cols, 3) of what the map draws of the layer, as QGIS's renderer gives it."""
    block = layer.renderer().block(1, layer.extent(), layer.width(), layer.height())
    rgb = np.array([[block.color(row, col) for col in range(layer.width())] for row in range(layer.height())],
                   np.uint32)
    return np.stack([(rgb >> 16) & 255, (rgb >> 8) & 255, rgb & 255], axis=-1)


def test_a_colour_table_draws_the_colour_relief_in_normal_mode_and_grey_goes_back_to_multiply(
        view, piece, provider, tmp_path):
    import processing
    show(view, piece)
    grey = shade(view)
    assert grey["outcome"] == "shaded" and view.layer.blendMode() == MULTIPLY
    pixels = view.canvas.mapSettings().outputSize()
    assert grey["cell_size"] == 30.0 and pixels.width() > 500
    # on the DEM's cells, twice the pixels': the cells that meet the extent
    assert abs(view.layer.width() - pixels.width() / 2) <= 1 and abs(view.layer.height() - pixels.height() / 2) <= 1

    view.panel.colours.setCurrentText("swiss")
    colour = shade(view)
    layer = view.layer
    assert colour["outcome"] == "shaded" and colour["extent"] == grey["extent"]
    assert layer.bandCount() == 4 and layer.blendMode() == NORMAL
    assert layer.renderer().type() == "multibandcolor" and layer.renderer().alphaBand() == 4
    rgba, transform = bands(layer.source())
    expected, expected_transform = the_cores(piece, colour, view, tmp_path, colours="swiss")
    assert transform == expected_transform
    np.testing.assert_array_equal(rgba, expected)
    assert (rgba[0] != rgba[2]).mean() > 0.5   # colours, not greys
    np.testing.assert_array_equal(drawn_colours(layer), np.moveaxis(rgba[:3], 0, -1))
    # Open in the algorithm: the colour relief's algorithm with the table, which gives the view
    parameters = view.algorithm_parameters()
    assert parameters["COLOURS"] == "swiss" and parameters["Z_FACTOR"] == 1.0
    run = processing.run("neuralhillshade:colour", dict(parameters, OUTPUT=str(tmp_path / "algorithm.tif")))
    np.testing.assert_array_equal(bands(run["OUTPUT"])[0], rgba)

    view.panel.colours.setCurrentText("grey")
    back = shade(view)
    layer = view.layer
    assert back["outcome"] == "shaded" and layer.bandCount() == 1 and layer.blendMode() == MULTIPLY
    renderer = layer.renderer()   # inputBand() since QGIS 3.38, where grayBand() is deprecated
    assert renderer.type() == "singlebandgray" and getattr(renderer, "inputBand", renderer.grayBand)() == 1
    levels, transform = bands(layer.source())
    np.testing.assert_array_equal(levels, the_cores(piece, back, view, tmp_path)[0])
    assert "COLOURS" not in view.algorithm_parameters()
    assert os.listdir(view.folder) == [os.path.basename(layer.source())]   # the colour view's file is gone


def test_a_table_that_cannot_be_read_is_told_in_one_sentence_and_the_last_view_stays(view, piece, tmp_path):
    show(view, piece)
    drawn = shade(view)
    source, renderer = view.layer.source(), view.layer.renderer().type()
    view.panel.colours.setCurrentText("table file…")
    assert shade(view) is None
    assert view.panel.status.text() == ("Colour table: choose a PNG or CSV file of your own, or a shipped table.")
    table = tmp_path / "bad.csv"
    table.write_text("grey, elevation, red, green, blue\n0, 0, 10, 20, 30\n0.5, high, 1, 2, 3\n")
    view.panel.colour_file.setFilePath(str(table))
    assert shade(view) is None
    status = view.panel.status.text()
    assert status.startswith(f"Line 3 of COLOURS {table} does not parse (0.5, high, 1, 2, 3): each row is grey")
    assert status.endswith(".") and ". " not in status and "\n" not in status   # one sentence
    assert view.views[-1] is drawn and view.layer.source() == source and view.layer.renderer().type() == renderer
    assert view.layer.blendMode() == MULTIPLY and os.listdir(view.folder) == [os.path.basename(source)]


def test_z_factor_makes_a_dem_in_feet_without_a_unit_look_like_the_one_in_metres(view, piece, in_feet):
    view.panel.model.setCurrentText(NETWORK)   # whose K range reads metres (Lambert's shading has no scale)
    show(view, piece, "metres")
    metres, transform = bands(shade(view)["path"])
    show(view, in_feet, "feet")
    view.panel.number_fields["z_factor"].setText("0.3048")
    converted = shade(view)
    assert converted["outcome"] == "shaded" and view.algorithm_parameters()["Z_FACTOR"] == 0.3048
    feet, same_transform = bands(converted["path"])
    assert same_transform == transform and np.abs(feet.astype(int) - metres).max() <= 1
    view.panel.number_fields["z_factor"].setText("")   # 1: the feet taken as metres, three times as steep
    steep, _ = bands(shade(view)["path"])
    assert np.abs(steep.astype(int) - metres).mean() > 10
