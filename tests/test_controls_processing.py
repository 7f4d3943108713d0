"""The cartographer's controls in QGIS: tone, water, a preview extent, the map scale and the
device, through processing.run, batch rows, a graphical model and qgis_process."""
import os
import shutil
import sys

import numpy as np
import pytest
from osgeo import gdal, ogr, osr
from qgis.core import (NULL, Qgis, QgsApplication, QgsFeature, QgsGeometry, QgsProcessingException,
                       QgsProcessingFeatureSourceDefinition, QgsProcessingModelAlgorithm,
                       QgsProcessingModelChildAlgorithm, QgsProcessingModelChildParameterSource,
                       QgsProcessingModelOutput, QgsProcessingModelParameter, QgsProcessingParameterDefinition,
                       QgsProcessingParameterExtent, QgsProcessingParameterFeatureSource,
                       QgsProcessingParameterRasterLayer, QgsProject, QgsVectorLayer)

from processing_run import model_output, run
from qgis_run import ROOT, shade as shade_from_the_shell
from rasters import assert_as_in_the_whole_run, dem, read
from recorder import Recorder
from relief_shading_plugin.core import ShadeOptions, parameter_named, shade_dem
from relief_shading_plugin.core.model import shipped_models
from relief_shading_plugin.core.water import memory_vectors
from relief_shading_plugin.shade_algorithm import POLYGONS

gdal.UseExceptions()
ogr.UseExceptions()
osr.UseExceptions()

OPTIONAL = (Qgis.ProcessingParameterFlag.Optional if hasattr(Qgis, "ProcessingParameterFlag")
            else QgsProcessingParameterDefinition.Flag.FlagOptional)
ADVANCED_FLAG = (Qgis.ProcessingParameterFlag.Advanced if hasattr(Qgis, "ProcessingParameterFlag")
                 else QgsProcessingParameterDefinition.Flag.FlagAdvanced)
# the controls' parameters in dialog order, with their (minimum, maximum) where they are numbers
CONTROLS = {"MAP_SCALE": (1000, None), "AERIAL_PERSPECTIVE": (-1, 1), "CONTRAST": (0.1, 10), "BRIGHTNESS": (-1, 1),
            "FLAT_DETAIL": (0, 1), "WATER": None, "WATER_NODATA": None, "EXTENT": None, "DEVICE": None}
NEUTRAL = {"AERIAL_PERSPECTIVE": 0, "CONTRAST": 1, "BRIGHTNESS": 0, "FLAT_DETAIL": 0}
# lakes drawn in longitude and latitude over the Mount St Helens DEM (NAD27 / UTM 10N), a few km wide
LAKE = "POLYGON((-122.22 46.14, -122.19 46.14, -122.19 46.17, -122.22 46.17, -122.22 46.14))"
POND = "POLYGON((-122.16 46.20, -122.14 46.20, -122.14 46.23, -122.16 46.23, -122.16 46.20))"


@pytest.fixture(scope="module")
def volcano():
    return dem("mount_st_helens_volcano_30m")


@pytest.fixture(scope="module")
def plain(provider, volcano, tmp_path_factory):
    """The volcano shaded with today's parameters only: what every control is compared with."""
    output = str(tmp_path_factory.mktemp("plain") / "plain.tif")
    run({"INPUT": volcano, "OUTPUT": output})
    return output


def pixels(path):
    return read(path)[0]


def metadata(path):
    return gdal.Open(path).GetMetadata()


def cell_offset(part, whole):
    """(row, col) of the first cell of raster `part` in raster `whole`; they must share one grid."""
    (x0, dx, _, y0, _, dy), (X0, DX, _, Y0, _, DY) = (gdal.Open(p).GetGeoTransform() for p in (part, whole))
    assert (dx, dy) == pytest.approx((DX, DY), rel=1e-9)
    col, row = (x0 - X0) / DX, (y0 - Y0) / DY
    assert (row, col) == pytest.approx((round(row), round(col)), abs=1e-6), "not on the whole run's cells"
    return round(row), round(col)


def spatial_reference(epsg=None, wkt=None):
    reference = osr.SpatialReference(wkt=wkt) if wkt else osr.SpatialReference()
    if epsg:
        reference.ImportFromEPSG(epsg)
    reference.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)   # x = longitude
    return reference


def transformed(wkt, epsg, target_wkt):
    geometry = ogr.CreateGeometryFromWkt(wkt)
    geometry.Transform(osr.CoordinateTransformation(spatial_reference(epsg), spatial_reference(wkt=target_wkt)))
    return geometry


def cells_inside(wkt, epsg, raster):
    """The cells of `raster` whose centres lie in polygon `wkt` (in EPSG:`epsg`), by GDAL, not QGIS."""
    dataset = gdal.Open(raster)
    mask = gdal.GetDriverByName("MEM").Create("", dataset.RasterXSize, dataset.RasterYSize, 1, gdal.GDT_Byte)
    mask.SetGeoTransform(dataset.GetGeoTransform())
    source = memory_vectors().CreateDataSource("")
    layer = source.CreateLayer("water", spatial_reference(wkt=dataset.GetProjection()), ogr.wkbPolygon)
    feature = ogr.Feature(layer.GetLayerDefn())
    feature.SetGeometry(transformed(wkt, epsg, dataset.GetProjection()))
    layer.CreateFeature(feature)
    gdal.RasterizeLayer(mask, [1], layer, burn_values=[1])
    return mask.ReadAsArray().astype(bool)


def interior(mask, cells=3):
    """The cells of `mask` at least `cells` cells away from its edge."""
    inner = mask.copy()
    for axis in (0, 1):
        for shift in range(1, cells + 1):
            inner &= np.roll(mask, shift, axis) & np.roll(mask, -shift, axis)
    return inner


def write_water(path, layers, epsg):
    """A GeoPackage with polygon layers {name: wkt in EPSG:4326}, stored in EPSG:`epsg`, in this order."""
    source = ogr.GetDriverByName("GPKG").CreateDataSource(str(path))
    for name, wkt in layers.items():
        layer = source.CreateLayer(name, spatial_reference(epsg), ogr.wkbPolygon)
        feature = ogr.Feature(layer.GetLayerDefn())
        geometry = ogr.CreateGeometryFromWkt(wkt)
        geometry.Transform(osr.CoordinateTransformation(spatial_reference(4326), spatial_reference(epsg)))
        feature.SetGeometry(geometry)
        layer.CreateFeature(feature)
    source = None
    return str(path)


def memory_water(*wkts, geometry="Polygon"):
    layer = QgsVectorLayer(f"{geometry}?crs=EPSG:4326", "water", "memory")
    features = []
    for wkt in wkts:
        feature = QgsFeature()
        feature.setGeometry(QgsGeometry.fromWkt(wkt))
        features.append(feature)
    assert layer.dataProvider().addFeatures(features)[0]
    layer.updateExtents()
    return layer


# --- the parameters ---------------------------------------------------------------------------------


def test_controls_are_registered_in_dialog_order_optional_short_and_explained(provider):
    algorithm = QgsApplication.processingRegistry().algorithmById("neuralhillshade:shade")
    names = [p.name() for p in algorithm.parameterDefinitions()]
    # after CELL_SIZE, before the advanced tiling; the device last of the advanced ones
    assert names[names.index("CELL_SIZE") + 1:names.index("BLEND")] == list(CONTROLS)[:-1]
    assert names[-2:] == ["DEVICE", "OUTPUT"]
    for name, limits in CONTROLS.items():
        parameter = algorithm.parameterDefinition(name)
        # a check box and a choice with their defaults need no " [optional]"
        assert bool(parameter.flags() & OPTIONAL) == (name not in ("WATER_NODATA", "DEVICE")), name
        assert len(parameter.description() + " [optional]") <= 50, parameter.description()
        assert len(parameter.help()) > 40 and "\n" not in parameter.help()
        assert f"<dd>{parameter.help()}</dd>" in algorithm.shortHelpString()
        advanced = parameter_named(name.lower()).group == "advanced"   # the table's
        assert advanced == (name == "DEVICE") == bool(parameter.flags() & ADVANCED_FLAG)
        if limits:
            assert parameter.defaultValue() is None and parameter.minimum() == limits[0]
            assert parameter.maximum() == (sys.float_info.max if limits[1] is None else limits[1])   # max: none
    assert algorithm.parameterDefinition("DEVICE").options() == ["auto", "cpu", "gpu"]
    assert algorithm.parameterDefinition("DEVICE").defaultValue() == "auto"
    assert algorithm.parameterDefinition("WATER_NODATA").defaultValue() is False
    assert algorithm.parameterDefinition("WATER").dataTypes() == [POLYGONS]


@pytest.mark.parametrize("name, value", [("CONTRAST", 0.05), ("CONTRAST", 11), ("AERIAL_PERSPECTIVE", -1.5),
                                         ("BRIGHTNESS", 1.2), ("FLAT_DETAIL", -0.1), ("MAP_SCALE", 500),
                                         ("DEVICE", "tpu")])
def test_values_out_of_range_are_refused_before_any_work(provider, volcano, tmp_path, name, value):
    with pytest.raises(QgsProcessingException, match=name):
        run({"INPUT": volcano, name: value, "OUTPUT": str(tmp_path / "out.tif")})
    assert os.listdir(tmp_path) == []


def test_water_must_be_polygons(provider, volcano, tmp_path):
    rivers = memory_water("LINESTRING(-122.22 46.14, -122.19 46.17)", geometry="LineString")
    with pytest.raises(QgsProcessingException, match="WATER"):
        run({"INPUT": volcano, "WATER": rivers, "OUTPUT": str(tmp_path / "out.tif")})


# --- defaults and the tone controls ---------------------------------------------------------------------


def test_defaults_and_neutral_values_shade_byte_for_byte_as_before(provider, volcano, plain, tmp_path):
    """Today's parameters give the core's own default shading; neutral or NULL controls change no byte."""
    core = str(tmp_path / "core.tif")
    shade_dem(volcano, core, shipped_models()["neural_swisstopo_smr100"], ShadeOptions())
    neutral, null = str(tmp_path / "neutral.tif"), str(tmp_path / "null.tif")
    run({"INPUT": volcano, **NEUTRAL, "WATER_NODATA": False, "DEVICE": "auto", "OUTPUT": neutral})
    run({"INPUT": volcano, "MODEL": NULL, **{name: NULL for name in CONTROLS}, "OUTPUT": null})
    expected = open(plain, "rb").read()
    assert [open(path, "rb").read() == expected for path in (core, neutral, null)] == [True] * 3


def _contrast(shading, cells):
    return shading[cells].astype(float).std()


def _slope_degrees(elevation, cell_m=30.0):
    rows, cols = np.gradient(elevation.astype(float), cell_m)
    return np.degrees(np.arctan(np.hypot(rows, cols)))


# each control's effect, in the cartographer's words: (name, value, what the shading must show)
EFFECTS = [
    ("BRIGHTNESS", 0.5, "lighter"), ("BRIGHTNESS", -0.5, "darker"),
    ("CONTRAST", 2, "more contrast"), ("CONTRAST", 0.5, "less contrast"),
    ("AERIAL_PERSPECTIVE", 0.8, "peaks crisper than valleys"), ("AERIAL_PERSPECTIVE", -0.8, "valleys crisper"),
    ("FLAT_DETAIL", 1, "detail on gentle slopes"),
]


@pytest.mark.parametrize("name, value, effect", EFFECTS)
def test_each_control_changes_the_shading_as_its_help_says(provider, volcano, plain, tmp_path, name, value,  # noqa
                                                           effect):
    output = str(tmp_path / "out.tif")
    run({"INPUT": volcano, name: value, "OUTPUT": output})
    before, after = pixels(plain).astype(float), pixels(output).astype(float)
    elevation = pixels(volcano)
    valid = (before > 0) & (after > 0)
    assert (after > 0).sum() == (before > 0).sum()   # the same cells shaded
    assert np.abs(after - before)[valid].mean() > 1, "no visible change"
    high, low = valid & (elevation > np.percentile(elevation[valid], 80)), \
        valid & (elevation < np.percentile(elevation[valid], 20))
    if effect in ("lighter", "darker"):
        assert (after[valid].mean() > before[valid].mean()) == (effect == "lighter")
    elif effect in ("more contrast", "less contrast"):
        assert (_contrast(after, valid) > _contrast(before, valid)) == (effect == "more contrast")
    elif effect.startswith(("peaks", "valleys")):
        gain_high, gain_low = _contrast(after, high) / _contrast(before, high), \
            _contrast(after, low) / _contrast(before, low)
        assert (gain_high > gain_low) == (value > 0), (gain_high, gain_low)
    else:
        slope = _slope_degrees(elevation)
        change = np.abs(after - before)
        gentle, steep = valid & (slope < 8), valid & (slope > 30)
        assert change[gentle].mean() > 2 * change[steep].mean(), (change[gentle].mean(), change[steep].mean())
    assert metadata(output)["NEURAL_HILLSHADE_MODEL"] == metadata(plain)["NEURAL_HILLSHADE_MODEL"]


# --- the preview extent ---------------------------------------------------------------------------------


def test_extent_in_another_crs_shades_those_cells_as_the_whole_run(provider, volcano, plain, tmp_path):
    """A preview drawn in longitude and latitude on a projected DEM: the cells it covers, as the whole run."""
    west, east, south, north = -122.22, -122.16, 46.15, 46.21
    output = str(tmp_path / "preview.tif")
    run({"INPUT": volcano, "EXTENT": f"{west},{east},{south},{north} [EPSG:4326]", "OUTPUT": output})
    preview, whole = pixels(output), pixels(plain)
    row, col = cell_offset(output, plain)
    assert_as_in_the_whole_run(preview, whole[row:row + preview.shape[0], col:col + preview.shape[1]])
    # the cells cover the box as GDAL turns it into the DEM's CRS, to the cell
    x_min, y_min, x_max, y_max = osr.CoordinateTransformation(
        spatial_reference(4326), spatial_reference(wkt=gdal.Open(volcano).GetProjection())).TransformBounds(
        west, south, east, north, 21)
    x0, dx, _, y0, _, dy = gdal.Open(output).GetGeoTransform()
    covered = np.array([x0, y0 + dy * preview.shape[0], x0 + dx * preview.shape[1], y0])
    # every cell the box meets, no more (a metre for how QGIS and GDAL may trace the box's curved edges)
    beyond = (covered - [x_min, y_min, x_max, y_max]) * [-1, -1, 1, 1]
    assert (beyond > -1).all() and (beyond < abs(dx) + 1).all(), beyond
    assert 0.2 < preview.size / whole.size < 0.5 and preview.min() > 0


def test_extent_in_the_dems_own_crs_is_x_min_x_max_y_min_y_max(provider, volcano, plain, tmp_path):
    """QGIS's extent string orders x min, x max, y min, y max; edges on cell edges take exactly those cells."""
    x0, dx, _, y0, _, dy = gdal.Open(volcano).GetGeoTransform()
    cols, rows = (100, 200), (150, 270)
    extent = f"{x0 + cols[0] * dx},{x0 + cols[1] * dx},{y0 + rows[1] * dy},{y0 + rows[0] * dy}"
    output = str(tmp_path / "preview.tif")
    run({"INPUT": volcano, "EXTENT": extent, "OUTPUT": output})
    assert cell_offset(output, plain) == (rows[0], cols[0])
    assert_as_in_the_whole_run(pixels(output), pixels(plain)[rows[0]:rows[1], cols[0]:cols[1]])


def test_extent_beside_the_dem_is_refused(provider, volcano, tmp_path):
    with pytest.raises(QgsProcessingException, match="(?i)extent"):
        run({"INPUT": volcano, "EXTENT": "10,11,50,51 [EPSG:4326]", "OUTPUT": str(tmp_path / "out.tif")})
    assert os.listdir(tmp_path) == []


# --- water ----------------------------------------------------------------------------------------------


def _water_cells(output, plain, wkt):
    """(cells of the lake by GDAL, cells the run left without data that the plain run shaded)."""
    return cells_inside(wkt, 4326, output), (pixels(output) == 0) & (pixels(plain) > 0)


def test_water_from_a_memory_layer_in_another_crs_as_no_data(provider, volcano, plain, tmp_path):
    output = str(tmp_path / "water.tif")
    run({"INPUT": volcano, "WATER": memory_water(LAKE), "WATER_NODATA": True, "OUTPUT": output})
    lake, emptied = _water_cells(output, plain, LAKE)
    assert lake.sum() > 5000 and (lake ^ emptied).sum() < 0.05 * lake.sum()   # the lake, to its shore
    assert pixels(output)[~lake & (pixels(plain) > 0)].min() > 0


def test_water_from_a_memory_layer_as_one_even_tone(provider, volcano, plain, tmp_path):
    output = str(tmp_path / "water.tif")
    run({"INPUT": volcano, "WATER": memory_water(LAKE), "OUTPUT": output})
    lake = interior(cells_inside(LAKE, 4326, output))
    shading, before = pixels(output), pixels(plain)
    assert len(np.unique(shading[lake])) == 1 and shading[lake][0] > 0
    assert before[lake].std() > 5   # the network had drawn the terrain there
    assert (shading == 0).sum() == (before == 0).sum()


def test_water_keeps_only_the_selected_lakes_when_asked(provider, volcano, plain, tmp_path):
    layer = memory_water(LAKE, POND)
    QgsProject.instance().addMapLayer(layer)
    try:
        centre = QgsGeometry.fromWkt(LAKE).centroid()
        layer.selectByIds([f.id() for f in layer.getFeatures() if f.geometry().contains(centre)])   # the lake
        assert layer.selectedFeatureCount() == 1
        output = str(tmp_path / "water.tif")
        run({"INPUT": volcano, "WATER": QgsProcessingFeatureSourceDefinition(layer.id(), True), "WATER_NODATA": True,
             "OUTPUT": output})
    finally:
        QgsProject.instance().removeMapLayer(layer.id())
    lake, emptied = _water_cells(output, plain, LAKE)
    pond = cells_inside(POND, 4326, output)
    assert pond.sum() > 2000 and not (emptied & pond).any()
    assert (lake ^ emptied).sum() < 0.05 * lake.sum()


def test_water_from_a_named_layer_of_a_geopackage_in_another_crs(provider, volcano, plain, tmp_path):
    """The second layer of a GeoPackage in Web Mercator: its lake, not the first layer's pond."""
    gpkg = write_water(tmp_path / "water.gpkg", {"ponds": POND, "lakes": LAKE}, 3857)
    output = str(tmp_path / "water.tif")
    run({"INPUT": volcano, "WATER": f"{gpkg}|layername=lakes", "WATER_NODATA": True, "OUTPUT": output})
    lake, emptied = _water_cells(output, plain, LAKE)
    assert (lake ^ emptied).sum() < 0.05 * lake.sum() and not (emptied & cells_inside(POND, 4326, output)).any()


# --- map scale and device -------------------------------------------------------------------------------


def test_map_scale_without_a_model_picks_the_25_m_network(provider, volcano, tmp_path):
    log, output = Recorder(), str(tmp_path / "scale.tif")
    run({"INPUT": volcano, "MAP_SCALE": 250000, "OUTPUT": output}, log.feedback())
    assert metadata(output)["NEURAL_HILLSHADE_MODEL"] == "neural_swisstopo_smr100_25m"
    # 0.1 mm at 1:250,000 is 25 m, finer than the DEM's 30 m cells: it keeps its own, and says why
    assert metadata(output)["NEURAL_HILLSHADE_CELL_SIZE_M"] == "30"
    assert any("MAP_SCALE 1:250,000" in line and "30 m" in line for line in log.lines), log.lines
    assert "MODEL left out: for MAP_SCALE 1:250,000, the shipped network trained on the cells nearest that scale, " \
           "neural_swisstopo_smr100_25m." in log.lines


def test_map_scale_sets_the_cells_as_cell_size_would(provider, volcano, tmp_path):
    """1:500,000 asks for 50 m cells: the same shading as CELL_SIZE 50 with the 25 m network."""
    by_scale, by_cells = str(tmp_path / "scale.tif"), str(tmp_path / "cells.tif")
    run({"INPUT": volcano, "MAP_SCALE": 500000, "MODEL": NULL, "OUTPUT": by_scale})
    run({"INPUT": volcano, "CELL_SIZE": 50, "MODEL": "neural_swisstopo_smr100_25m", "OUTPUT": by_cells})
    assert np.array_equal(pixels(by_scale), pixels(by_cells)) and metadata(by_scale) == metadata(by_cells)
    assert float(metadata(by_scale)["NEURAL_HILLSHADE_CELL_SIZE_M"]) == pytest.approx(50, rel=1e-3)


@pytest.mark.parametrize("given, expected", [
    ({"MODEL": "neural_swisstopo_smr100"}, "neural_swisstopo_smr100"),   # the dialog's choice stays
    ({"MODEL": "analytic_lambert"}, "analytic_lambert"),
    ({"MODEL_FILE": shipped_models()["analytic_lambert"]}, "analytic_lambert"),
    ({"MODEL": NULL, "MAP_SCALE": 50000}, "neural_swisstopo_smr100"),   # 5 m cells: the 10 m network fits
    ({"MODEL": NULL}, "neural_swisstopo_smr100_25m"),   # NULL, as left out: the scale chooses
])
def test_a_given_model_wins_over_the_map_scale(provider, volcano, tmp_path, given, expected):
    output = str(tmp_path / "out.tif")
    run({"INPUT": volcano, "MAP_SCALE": 250000, **given, "OUTPUT": output})
    assert metadata(output)["NEURAL_HILLSHADE_MODEL_FILE"] == expected + ".onnx"


@pytest.mark.parametrize("model, hinted", [("neural_swisstopo_smr100", True), ("neural_swisstopo_smr100_25m", False)])
def test_a_model_that_does_not_fit_the_map_scale_is_named_in_the_log(provider, volcano, tmp_path, model,
                                                                     hinted):
    """The dialog always hands over a MODEL: the log says when another shipped network fits the scale."""
    log = Recorder()
    run({"INPUT": volcano, "MAP_SCALE": 250000, "MODEL": model, "OUTPUT": str(tmp_path / "out.tif")}, log.feedback())
    hint = "the shipped network neural_swisstopo_smr100_25m, trained on the cells nearest that scale, fits better"
    assert any(hint in line for line in log.lines) == hinted, log.lines


def _has_gpu():
    import onnxruntime
    from relief_shading_plugin.core.model import GPU_PROVIDERS
    return bool(set(GPU_PROVIDERS) & set(onnxruntime.get_available_providers()))


def test_device_gpu_without_one_says_what_to_install_and_cpu_runs(provider, volcano, plain, tmp_path):
    cpu, gpu = str(tmp_path / "cpu.tif"), str(tmp_path / "gpu.tif")
    log = Recorder()
    run({"INPUT": volcano, "DEVICE": "cpu", "OUTPUT": cpu}, log.feedback())
    assert np.array_equal(pixels(cpu), pixels(plain))
    assert any("CPU" in line and "onnxruntime" in line for line in log.lines), log.lines
    if _has_gpu():
        run({"INPUT": volcano, "DEVICE": "gpu", "OUTPUT": gpu})
        assert np.abs(pixels(gpu).astype(int) - pixels(plain)).max() <= 2
        return
    with pytest.raises(QgsProcessingException, match="DEVICE is gpu, but this onnxruntime offers no GPU.*install"):
        run({"INPUT": volcano, "DEVICE": "gpu", "OUTPUT": gpu})
    assert not os.path.exists(gpu)


# --- batch, graphical model, qgis_process ---------------------------------------------------------------


def _every_control(volcano, gpkg, output):
    """Parameters as the Batch Processing panel fills a row: strings for the layer and the extent."""
    return {"INPUT": volcano, "MAP_SCALE": 250000, "AERIAL_PERSPECTIVE": 0.4, "CONTRAST": 1.5, "BRIGHTNESS": 0.2,
            "FLAT_DETAIL": 0.5, "WATER": f"{gpkg}|layername=lakes", "WATER_NODATA": True,
            "EXTENT": "-122.23,-122.15,46.13,46.20 [EPSG:4326]", "DEVICE": "cpu", "OUTPUT": output}


@pytest.fixture(scope="module")
def every_control(provider, volcano, tmp_path_factory):
    """One run with every control set, from processing.run: (its parameters, the shading)."""
    folder = tmp_path_factory.mktemp("every")
    parameters = _every_control(volcano, write_water(folder / "water.gpkg", {"ponds": POND, "lakes": LAKE}, 3857),
                                str(folder / "every.tif"))
    run(parameters)
    return parameters, parameters["OUTPUT"]


def test_every_control_at_once(every_control, plain):
    _, output = every_control
    assert metadata(output)["NEURAL_HILLSHADE_MODEL"] == "neural_swisstopo_smr100_25m"
    row, col = cell_offset(output, plain)
    shading = pixels(output)
    assert (row, col) != (0, 0) and shading.size < pixels(plain).size
    lake = cells_inside(LAKE, 4326, output)
    assert lake.sum() > 5000 and (shading[interior(lake)] == 0).all() and shading[~lake].std() > 5


def test_batch_rows_with_controls_on_a_projected_and_a_geographic_dem(provider, tmp_path):
    """Two rows as Batch Processing runs them; the geographic DEM's preview drawn in a projected CRS
    (UTM 32N) comes out on the whole run's cells with its pixels."""
    lowland = dem("kattegat_coast_lowland_3arcsec")
    rows = {"whole": {"INPUT": lowland, "CELL_SIZE": 250, "FLAT_DETAIL": 0.7, "BRIGHTNESS": -0.2},
            "preview": {"INPUT": lowland, "CELL_SIZE": 250, "FLAT_DETAIL": 0.7, "BRIGHTNESS": -0.2,
                        "EXTENT": "640000,680000,6350000,6400000 [EPSG:32632]"}}
    for name, row in rows.items():
        run({**row, "OUTPUT": str(tmp_path / f"{name}.tif")})
    whole, preview = str(tmp_path / "whole.tif"), str(tmp_path / "preview.tif")
    top, left = cell_offset(preview, whole)
    part = pixels(preview)
    assert 0.02 < part.size / pixels(whole).size < 0.5
    assert_as_in_the_whole_run(part, pixels(whole)[top:top + part.shape[0], left:left + part.shape[1]])
    assert gdal.Open(preview).GetSpatialRef().IsSame(gdal.Open(lowland).GetSpatialRef())


def _static(value):
    return [QgsProcessingModelChildParameterSource.fromStaticValue(value)]


def _input(name):
    return [QgsProcessingModelChildParameterSource.fromModelParameter(name)]


def test_graphical_model_with_the_controls_saved_and_loaded(provider, volcano, every_control, tmp_path):
    """A model made in the Graphical Modeler: the lakes and the preview area as its inputs, the tone
    controls fixed in the shading step (no MODEL set: the map scale picks it), saved and opened again."""
    parameters, expected = every_control
    model = QgsProcessingModelAlgorithm("Preview with lakes", "tests")
    for definition in (QgsProcessingParameterRasterLayer("dem", "DEM"),
                       QgsProcessingParameterFeatureSource("lakes", "Lakes", [POLYGONS]),
                       QgsProcessingParameterExtent("area", "Area")):
        model.addModelParameter(definition, QgsProcessingModelParameter(definition.name()))
    child = QgsProcessingModelChildAlgorithm("neuralhillshade:shade")
    child.setChildId("shade")
    child.addParameterSources("INPUT", _input("dem"))
    child.addParameterSources("WATER", _input("lakes"))
    child.addParameterSources("EXTENT", _input("area"))
    for name in ("MAP_SCALE", "AERIAL_PERSPECTIVE", "CONTRAST", "BRIGHTNESS", "FLAT_DETAIL", "WATER_NODATA", "DEVICE"):
        child.addParameterSources(name, _static(parameters[name]))
    output = QgsProcessingModelOutput("shading", "Shading")
    output.setChildId("shade")
    output.setChildOutputName("OUTPUT")
    child.setModelOutputs({"shading": output})
    model.addChildAlgorithm(child)
    path = str(tmp_path / "preview.model3")
    assert model.toFile(path)
    loaded = QgsProcessingModelAlgorithm()
    assert loaded.fromFile(path)
    import processing
    shading = str(tmp_path / "shading.tif")
    output = model_output(loaded, "shading")
    results = processing.run(loaded, {"dem": volcano, "lakes": parameters["WATER"], "area": parameters["EXTENT"],
                                      output: shading})
    assert results[output] == shading
    assert np.array_equal(pixels(shading), pixels(expected))
    assert metadata(shading) == metadata(expected)


@pytest.fixture(scope="module")
def plugin_folder(tmp_path_factory):
    """The plugin from this source tree in a plugins folder, as the zip unpacks it (models beside it)."""
    folder = tmp_path_factory.mktemp("plugins")
    plugin = folder / "neural_hillshade"
    shutil.copytree(os.path.join(ROOT, "relief_shading_plugin"), plugin,
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(os.path.join(ROOT, "metadata.txt"), plugin)
    os.symlink(os.path.join(ROOT, "models"), plugin / "models")
    return str(folder), str(tmp_path_factory.mktemp("profile") / "profile")


def test_qgis_process_takes_every_control_as_text(plugin_folder, every_control, tmp_path):
    """From the shell every value is text and MODEL is absent: the same shading as processing.run's."""
    parameters, expected = every_control
    output = str(tmp_path / "shell.tif")
    _, results = shade_from_the_shell({**parameters, "WATER_NODATA": "true", "OUTPUT": output}, *plugin_folder)
    assert results["results"]["OUTPUT"] == output
    assert np.array_equal(pixels(output), pixels(expected)) and metadata(output) == metadata(expected)


# --- what the dialog shows for a field left empty ------------------------------------------------------


SHOWN = {"AZIMUTH": 315, "AERIAL_PERSPECTIVE": 0, "CONTRAST": 1, "BRIGHTNESS": 0, "FLAT_DETAIL": 0}
CHOSEN_FOR_YOU = ("K_MIN", "K_MAX", "Z_MIN", "Z_MAX", "CELL_SIZE", "MAP_SCALE")


def test_fields_with_a_neutral_value_show_it_and_shade_as_left_out(provider, volcano, plain, tmp_path):
    """The dialog shows the value a control stands at (QGIS's GUI default); a run at it writes the same
    bytes as a run with it left out. Fields that the run chooses from the DEM show none."""
    algorithm = QgsApplication.processingRegistry().algorithmById("neuralhillshade:shade")
    definitions = {name: algorithm.parameterDefinition(name) for name in (*SHOWN, *CHOSEN_FOR_YOU)}
    assert {name: definitions[name].guiDefaultValueOverride() for name in SHOWN} == SHOWN
    assert {name: definitions[name].guiDefaultValueOverride() for name in CHOSEN_FOR_YOU} == \
        dict.fromkeys(CHOSEN_FOR_YOU, None)
    # left out from a script or qgis_process, each stays empty: the core's own default
    assert {name: definitions[name].defaultValue() for name in (*SHOWN, *CHOSEN_FOR_YOU)} == \
        dict.fromkeys((*SHOWN, *CHOSEN_FOR_YOU))
    shown = str(tmp_path / "shown.tif")
    run({"INPUT": volcano, **SHOWN, "OUTPUT": shown})
    assert open(shown, "rb").read() == open(plain, "rb").read()
