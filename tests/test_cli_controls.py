"""The cartographer's controls of `neural-hillshade` (tone, water, extent, map scale, device): each reaches
the core and gives its pixels, in one process and on a Dask cluster; bad values are one line, exit 2."""
import numpy as np
import pytest
from osgeo import gdal, ogr, osr

from command_line import assert_same_shading, bad, cli
from rasters import assert_as_in_the_whole_run
from relief_shading_plugin.core import ShadeOptions, shade_dem
from relief_shading_plugin.core.model import GPU_PROVIDERS, model_for_map_scale, shipped_models
from shading import LAMBERT

gdal.UseExceptions()
ogr.UseExceptions()
osr.UseExceptions()

NETWORK = "models/neural_swisstopo_smr100.onnx"


def write_water(path, dem, lakes, decoy=None):
    """A GeoPackage of polygons in EPSG:4326 (not the DEM's CRS): layer `lakes` holds rectangles given in
    cells of the DEM, (col, row, width, height); a first layer `fields`, with `decoy`, comes before it."""
    dataset = gdal.Open(str(dem))
    x0, dx, _, y0, _, dy = dataset.GetGeoTransform()
    grid_crs, wgs84 = osr.SpatialReference(), osr.SpatialReference()
    grid_crs.ImportFromWkt(dataset.GetProjection())
    wgs84.ImportFromEPSG(4326)
    for srs in (grid_crs, wgs84):
        srs.SetAxisMappingStrategy(osr.OAMS_TRADITIONAL_GIS_ORDER)
    to_wgs84 = osr.CoordinateTransformation(grid_crs, wgs84)
    source = ogr.GetDriverByName("GPKG").CreateDataSource(str(path))
    for name, rectangles in (("fields", [decoy] if decoy else []), ("lakes", lakes)):
        layer = source.CreateLayer(name, wgs84, ogr.wkbPolygon)
        for col, row, width, height in rectangles:
            ring = ogr.Geometry(ogr.wkbLinearRing)
            for c, r in ((col, row), (col + width, row), (col + width, row + height), (col, row + height), (col, row)):
                ring.AddPoint_2D(x0 + c * dx, y0 + r * dy)
            polygon = ogr.Geometry(ogr.wkbPolygon)
            polygon.AddGeometry(ring)
            polygon.Transform(to_wgs84)
            feature = ogr.Feature(layer.GetLayerDefn())
            feature.SetGeometry(polygon)
            layer.CreateFeature(feature)
    source = None
    return str(path)


@pytest.fixture(scope="module")
def lakes(piece, tmp_path_factory):
    """Two lakes in the piece's valleys and hills; a decoy polygon in the first layer, elsewhere."""
    return write_water(tmp_path_factory.mktemp("water") / "water.gpkg", piece,
                       [(60, 220, 150, 90), (420, 40, 120, 70)], decoy=(300, 300, 100, 60))


@pytest.fixture(scope="module")
def default_shading(piece, tmp_path_factory):
    """The command's shading of the piece with every control left as it is."""
    output = tmp_path_factory.mktemp("default") / "out.tif"
    done = cli(piece, output)
    assert done.returncode == 0, done.stderr
    return gdal.Open(str(output)).ReadAsArray()


def core(dem, folder, model=NETWORK, **options):
    path = str(folder / "core.tif")
    shade_dem(str(dem), path, model, ShadeOptions(**options))
    return path


def flags(options):
    """Command-line options for ShadeOptions fields: --name value, a bare --name for True."""
    words = []
    for name, value in options.items():
        words.append(f"--{name.replace('_', '-')}")
        if value is not True:
            words.extend(map(str, value) if isinstance(value, tuple) else [str(value)])
    return words


def test_help_names_the_controls():
    done = cli("--help")
    assert done.returncode == 0
    for words in ("--aerial-perspective", "--contrast", "--brightness", "--flat-detail", "--water", "--water-layer",
                  "--water-nodata", "--extent XMIN YMIN XMAX YMAX", "DEM's CRS", "--map-scale DENOMINATOR",
                  "--device {auto,cpu,gpu}", "tone:", "water:"):
        assert words in done.stdout, words


@pytest.mark.parametrize("options", [
    {"aerial_perspective": 0.6}, {"aerial_perspective": -0.5}, {"contrast": 1.8}, {"contrast": 0.4},
    {"brightness": 0.4}, {"brightness": -0.3}, {"flat_detail": 0.8},
    {"aerial_perspective": 0.3, "contrast": 1.2, "brightness": 0.1, "flat_detail": 0.5, "azimuth": 200.0},
], ids=lambda options: "_".join(f"{name}={value}" for name, value in options.items()))
def test_each_tone_control_reaches_the_core(piece, out_dir, tmp_path, default_shading, options):
    done = cli(*flags(options), piece, out_dir / "out.tif")
    assert done.returncode == 0, done.stderr
    assert_same_shading(out_dir / "out.tif", core(piece, tmp_path, **options))
    assert not np.array_equal(gdal.Open(str(out_dir / "out.tif")).ReadAsArray(), default_shading)
    assert "Tone: --" in done.stdout and "_" not in done.stdout.split("Tone: ")[1].split(";")[0]   # options' names


@pytest.mark.parametrize("options", [{"water_layer": "lakes"}, {"water_layer": "fields"},
                                     {"water_layer": "lakes", "water_nodata": True}],
                         ids=["lakes", "another-layer", "as-nodata"])
def test_water_reaches_the_core(piece, lakes, out_dir, tmp_path, default_shading, options):
    done = cli("--water", lakes, *flags(options), piece, out_dir / "out.tif")
    assert done.returncode == 0, done.stderr
    assert_same_shading(out_dir / "out.tif", core(piece, tmp_path, water=lakes, **options))
    shading = gdal.Open(str(out_dir / "out.tif")).ReadAsArray()
    lake, decoy = shading[230:300, 70:200], shading[310:350, 310:390]   # inside the polygons, off their shores
    assert not np.array_equal(shading, default_shading)
    if options["water_layer"] == "fields":   # the decoy's cells are water, the lakes' are not
        assert len(np.unique(decoy)) == 1 and len(np.unique(lake)) > 1
    elif options.get("water_nodata"):
        assert (lake == 0).all() and (shading[:200, :400] > 0).all()
    else:
        assert len(np.unique(lake)) == 1 and lake[0, 0] > 0 and len(np.unique(decoy)) > 1, "one even tone"


def test_the_water_layer_is_the_first_without_water_layer(piece, lakes, out_dir, tmp_path):
    done = cli("--water", lakes, piece, out_dir / "out.tif")
    assert done.returncode == 0, done.stderr
    assert_same_shading(out_dir / "out.tif", core(piece, tmp_path, water=lakes, water_layer="fields"))


def _cells(reference, col, row, width, height, folder):
    """A GeoTIFF of those cells of the raster `reference`, metadata and all."""
    path = str(folder / "cells.tif")
    gdal.Translate(path, str(reference), srcWin=[col, row, width, height])
    return path


def _extent(geotransform, col, row, width, height, inset=0.0):
    """The rectangle (XMIN YMIN XMAX YMAX) of those cells of a grid, shrunk by `inset` cells on each side."""
    x0, dx, _, y0, _, dy = geotransform
    return (x0 + (col + inset) * dx, y0 + (row + height - inset) * dy,
            x0 + (col + width - inset) * dx, y0 + (row + inset) * dy)


@pytest.mark.parametrize("options, cells, inset", [
    ([], (100, 50, 300, 200), 0.0),                  # the rectangle on cell edges
    ([], (0, 0, 257, 400), 0.0),                     # at the raster's corner and edges
    ([], (333, 111, 201, 150), 0.3),                 # inside cells: the cells it meets
    (["--cell-size", "45", "--azimuth", "100"], (80, 40, 200, 150), 0.3),   # resampled cells, the light turned
    (["--cell-size", "45"], (80, 40, 200, 150), 0.0),   # edges read off the grid: 39.99999999999546 cells down
    (["--aerial-perspective", "0.5", "--contrast", "1.5"], (200, 100, 250, 180), 0.0),
], ids=["on-cell-edges", "at-the-corner", "inside-cells", "resampled-turned", "resampled-on-cell-edges", "toned"])
def test_an_extent_shades_those_cells_as_the_whole_shading(piece, tmp_path, options, cells, inset):
    whole = tmp_path / "whole.tif"
    done = cli(*options, piece, whole)
    assert done.returncode == 0, done.stderr
    extent = _extent(gdal.Open(str(whole)).GetGeoTransform(), *cells, inset)
    preview = tmp_path / "out" / "preview.tif"
    preview.parent.mkdir()
    done = cli(*options, "--extent", *extent, piece, preview)
    assert done.returncode == 0, done.stderr
    ours, theirs = gdal.Open(str(preview)), gdal.Open(_cells(whole, *cells, tmp_path))
    assert ours.GetGeoTransform() == theirs.GetGeoTransform() and ours.GetMetadata() == theirs.GetMetadata()
    assert_as_in_the_whole_run(ours.ReadAsArray(), theirs.ReadAsArray())


def test_the_map_scale_chooses_the_cells_and_the_network(piece, out_dir, tmp_path):
    done = cli("--map-scale", "500000", piece, out_dir / "out.tif")
    assert done.returncode == 0, done.stderr
    assert "--map-scale 1:500,000 asks for cells of 50 m" in done.stdout
    network = model_for_map_scale(shipped_models(), 500000)
    assert_same_shading(out_dir / "out.tif", core(piece, tmp_path, network, map_scale=500000.0))
    metadata = gdal.Open(str(out_dir / "out.tif")).GetMetadata()
    assert float(metadata["NEURAL_HILLSHADE_CELL_SIZE_M"]) == pytest.approx(50)   # 0.1 mm at 1:500,000
    assert metadata["NEURAL_HILLSHADE_MODEL_FILE"] == "neural_swisstopo_smr100_25m.onnx"   # the nearest cells


@pytest.mark.parametrize("model", [["--model", "neural_swisstopo_smr100"], ["--model-file", LAMBERT]],
                         ids=["--model", "--model-file"])
def test_a_model_given_stays_with_a_map_scale(piece, out_dir, tmp_path, model):
    done = cli(*model, "--map-scale", "500000", piece, out_dir / "out.tif")
    assert done.returncode == 0, done.stderr
    path = shipped_models()[model[1]] if model[0] == "--model" else LAMBERT
    assert_same_shading(out_dir / "out.tif", core(piece, tmp_path, path, map_scale=500000.0))


def test_the_cell_size_wins_over_the_map_scale(piece, out_dir, tmp_path):
    done = cli("--model-file", LAMBERT, "--map-scale", "500000", "--cell-size", "40", piece, out_dir / "out.tif")
    assert done.returncode == 0, done.stderr
    assert_same_shading(out_dir / "out.tif", core(piece, tmp_path, LAMBERT, cell_size=40.0))


def test_the_cpu_device(piece, out_dir, tmp_path):
    done = cli("--model-file", LAMBERT, "--device", "cpu", piece, out_dir / "out.tif")
    assert done.returncode == 0, done.stderr
    assert_same_shading(out_dir / "out.tif", core(piece, tmp_path, LAMBERT, device="cpu"))


def test_a_gpu_asked_for_where_onnxruntime_has_none(piece, out_dir):
    """This machine's onnxruntime runs on the CPU only: one line that names the package bringing a GPU."""
    import onnxruntime
    if set(GPU_PROVIDERS) & set(onnxruntime.get_available_providers()):
        pytest.skip("this onnxruntime offers a GPU")
    bad(["--device", "gpu", piece, out_dir / "out.tif"], "onnxruntime-gpu", out_dir)


@pytest.mark.parametrize("options, message", [
    (["--aerial-perspective", "1.5"], "argument --aerial-perspective: 1.5 is out of range: give from -1 to 1"),
    (["--aerial-perspective", "much"], "argument --aerial-perspective: 'much' is not a number"),
    (["--contrast", "0"], "argument --contrast: 0 is out of range: give from 0.1 to 10"),
    (["--contrast", "12"], "argument --contrast: 12 is out of range: give from 0.1 to 10"),
    (["--brightness", "-2"], "argument --brightness: -2 is out of range: give from -1 to 1"),
    (["--flat-detail", "-0.1"], "argument --flat-detail: -0.1 is out of range: give from 0 to 1"),
    (["--flat-detail", "1.01"], "argument --flat-detail: 1.01 is out of range"),
    (["--map-scale", "0"], "argument --map-scale: 0 is out of range: give at least 1"),
    (["--map-scale", "1:25000"], "argument --map-scale: '1:25000' is not a number"),
    (["--device", "tpu"], "argument --device: invalid choice: 'tpu'"),
    (["--extent", "1", "2", "three", "4"], "argument --extent: 'three' is not a number"),
    (["--water-nodata"], "give --water too"),
    (["--water-layer", "lakes"], "give --water too"),
    (["--water", "/nowhere/lakes.gpkg"], "--water /nowhere/lakes.gpkg cannot be read"),
], ids=lambda value: "_".join(value) if isinstance(value, list) else None)
def test_bad_control_values(piece, out_dir, options, message):
    bad([*options, piece, out_dir / "out.tif"], message, out_dir)


def test_too_few_numbers_for_an_extent(piece, out_dir):
    bad([piece, out_dir / "out.tif", "--extent", "1", "2", "3"], "argument --extent: expected 4 arguments", out_dir)


def test_bad_extents_and_water_layers(piece, lakes, out_dir):
    """What only the core can judge: an extent beside the DEM or upside down, a layer that is not there."""
    x0, dx, _, y0, _, dy = gdal.Open(piece).GetGeoTransform()
    beside = (x0 - 5000, y0 - 3000, x0 - 1000, y0 - 1000)
    upside_down = (x0 + 3000, y0 - 1000, x0 + 1000, y0 - 3000)
    for extent in (beside, upside_down):
        bad(["--extent", *extent, piece, out_dir / "out.tif"], "--extent", out_dir)
    bad(["--water", lakes, "--water-layer", "rivers", piece, out_dir / "out.tif"], "has no layer 'rivers'", out_dir)


# on a Dask cluster (the fixture `cluster`): the same pixels as one process

@pytest.mark.parametrize("water", [False, True], ids=["extent", "extent-water"])
def test_an_extent_and_water_on_a_cluster(cluster, terrain, tmp_path, water):
    """An extent at the terrain's corner without data, in blocks of 200 from its corner (two of them in the
    hole, left empty); with water, whose mask the workers read from the run's folder."""
    dataset = gdal.Open(terrain)
    cells = (1300, 650, 550, 350)
    extent = _extent(dataset.GetGeoTransform(), *cells)
    options = {"extent": extent, "azimuth": 250.0}
    if water:
        options["water"] = write_water(tmp_path / "water.gpkg", terrain, [(1250, 600, 300, 150), (1700, 640, 80, 40)])
    output = tmp_path / "out" / "shading.tif"
    output.parent.mkdir()
    done = cli("--model-file", LAMBERT, *flags(options), "--scheduler", cluster.address, "--block-size", 200,
               terrain, output)
    assert done.returncode == 0, done.stderr
    assert "Shading 4 blocks of up to 200 x 200 cells on 2 workers (2 blocks without data left empty)" in done.stdout
    reference = core(terrain, tmp_path, LAMBERT, **options)
    assert_same_shading(output, reference)
    assert gdal.Open(str(output)).RasterXSize == cells[2] and gdal.Open(str(output)).RasterYSize == cells[3]
    one_process = tmp_path / "one.tif"
    assert cli("--model-file", LAMBERT, *flags(options), terrain, one_process).returncode == 0
    np.testing.assert_array_equal(gdal.Open(str(output)).ReadAsArray(), gdal.Open(str(one_process)).ReadAsArray())
