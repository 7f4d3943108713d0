"""The colour relief (neuralhillshade:colour) from the shell: qgis_process with the packaged plugin, on the
Interlaken DEM (DHM25), the lakes of the Interlaken Terrain Tiles DEM and Mount St Helens' nodata corners."""
import os

import numpy as np
import pytest
from osgeo import gdal

from qgis_run import shade
from rasters import INTERLAKEN, ROOT, dem, read

gdal.UseExceptions()

DHM25 = os.path.join(ROOT, "training", "data", "dem_dhm25_25m.tif")
SWISS = os.path.join(ROOT, "relief_shading_plugin", "core", "colours", "swiss.csv")
CORNERS = {"bottom left": (0, 0, (20, 40, 160)), "bottom right": (1, 0, (250, 200, 30)),
           "top left": (0, 1, (90, 10, 60)), "top right": (1, 1, (240, 250, 245))}   # grey, elevation, colour
LOW, HIGH = 800, 1600   # Z_MIN, Z_MAX within DHM25's 559-2006 m: ground below and above is held at the ends


def colour(parameters, installed, check=True):
    return shade(parameters, *installed, check=check, algorithm="colour")


def rgba(path):
    return gdal.Open(str(path)).ReadAsArray().astype(int)


@pytest.fixture(scope="module")
def interlaken(installed, tmp_path_factory):
    """{name: file} of the grey shading of DHM25 on 10 m cells and its colour reliefs in swiss and grey."""
    folder = tmp_path_factory.mktemp("interlaken")
    files = {name: str(folder / f"{name}.tif") for name in ("shading", "swiss", "grey")}
    shade({"INPUT": DHM25, "CELL_SIZE": 10, "OUTPUT": files["shading"]}, *installed)
    colour({"INPUT": DHM25, "CELL_SIZE": 10, "OUTPUT": files["swiss"]}, installed)
    colour({"INPUT": DHM25, "CELL_SIZE": 10, "COLOURS": "grey", "OUTPUT": files["grey"]}, installed)
    return files


def test_an_rgba_geotiff_on_the_grid_of_the_shading(interlaken):
    shading, relief = gdal.Open(interlaken["shading"]), gdal.Open(interlaken["swiss"])
    assert (relief.RasterXSize, relief.RasterYSize) == (shading.RasterXSize, shading.RasterYSize) == (875, 600)
    assert relief.GetGeoTransform() == shading.GetGeoTransform()
    assert relief.GetSpatialRef().IsSame(shading.GetSpatialRef())
    bands = [relief.GetRasterBand(i) for i in range(1, 5)]
    assert [gdal.GetColorInterpretationName(b.GetColorInterpretation()) for b in bands] == [
        "Red", "Green", "Blue", "Alpha"]
    assert all(b.DataType == gdal.GDT_Byte for b in bands)
    assert (bands[3].ReadAsArray() == 255).all()   # DHM25 has no holes
    assert relief.GetMetadataItem("NEURAL_HILLSHADE_COLOURS") == "swiss"
    assert relief.GetMetadataItem("TIFFTAG_COPYRIGHT") == shading.GetMetadataItem("TIFFTAG_COPYRIGHT")


def test_grey_is_the_grey_shading_byte_for_byte(interlaken):
    grey, shading = rgba(interlaken["grey"]), read(interlaken["shading"])[0]
    for band in grey[:3]:
        np.testing.assert_array_equal(band, shading)


def thirds(interlaken):
    """(grey 0-1, colours, lowest third, highest third) of the swiss relief's cells."""
    levels = read(interlaken["shading"])[0].astype(float)
    elevation = gdal.Warp("", DHM25, format="MEM", width=875, height=600, resampleAlg="cubic").ReadAsArray()
    relative = (elevation - elevation.min()) / np.ptp(elevation)
    return (levels - 1) / 254, rgba(interlaken["swiss"]), relative < 1 / 3, relative >= 2 / 3


def test_swiss_lights_are_warm_and_shadows_cool_on_high_ground(interlaken):
    grey, colours, _, high = thirds(interlaken)
    warmth = colours[0] - colours[2]   # red minus blue
    lights, shadows = warmth[high & (grey > 0.75)], warmth[high & (grey < 0.35)]
    assert min(lights.size, shadows.size) > 1000
    print(f"upper third: red minus blue {lights.mean():.1f} in the lights, {shadows.mean():.1f} in the shadows")
    assert lights.mean() - shadows.mean() >= 20


def test_swiss_colours_one_grey_differently_low_and_high(interlaken):
    grey, colours, low, high = thirds(interlaken)
    mid = np.abs(grey - 0.5) <= 0.05
    assert min((mid & low).sum(), (mid & high).sum()) > 1000
    difference = [band[mid & high].mean() - band[mid & low].mean() for band in colours[:3]]
    print("mid grey, highest third minus lowest, red green blue:", np.round(difference, 1))
    assert max(np.abs(difference)) >= 20


def ramp_shading(grid_of, path, hole=True):
    """A grey shading on the grid of the raster `grid_of`: grey levels from 1 to 255 in steps of 2 across
    each 128 columns, again and again, and a hole."""
    source = gdal.Open(grid_of)
    width, height = source.RasterXSize, source.RasterYSize
    levels = np.repeat(1 + np.arange(width)[None, :] % 128 * 2, height, 0).astype(np.uint8)
    if hole:
        levels[50:90, 100:160] = 0
    shading = gdal.GetDriverByName("GTiff").Create(str(path), width, height, 1, gdal.GDT_Byte)
    shading.SetGeoTransform(source.GetGeoTransform())
    shading.SetProjection(source.GetProjection())
    shading.GetRasterBand(1).WriteArray(levels)
    shading.GetRasterBand(1).SetNoDataValue(0)
    shading = None
    return str(path), levels


def corner_table(path):
    """A 2 x 2 PNG table: grey across, dark at the left; elevation down, high at the top."""
    pixels = np.zeros((3, 2, 2), np.uint8)
    for grey, elevation, colour_of in CORNERS.values():
        pixels[:, 1 - elevation, grey] = colour_of
    gdal.Translate(str(path), gdal_array_dataset(pixels), format="PNG")
    return str(path)


def gdal_array_dataset(bands):
    dataset = gdal.GetDriverByName("MEM").Create("", bands.shape[2], bands.shape[1], len(bands), gdal.GDT_Byte)
    for index, band in enumerate(bands, 1):
        dataset.GetRasterBand(index).WriteArray(band)
    return dataset


def in_feet(path):
    """DHM25 in feet, its band's unit saying so: Z_MIN and Z_MAX stay in metres."""
    feet = gdal.Translate(str(path), DHM25, scaleParams=[[0, 0.3048, 0, 1]], outputType=gdal.GDT_Float32)
    feet.GetRasterBand(1).SetUnitType("ft")
    feet = None
    return str(path)


@pytest.mark.parametrize("unit", ["metres", "feet"])
def test_a_table_s_corners_exactly_its_midpoints_bilinear_and_elevations_held_beyond_z_min_z_max(installed,
                                                                                               tmp_path, unit):
    shading, levels = ramp_shading(DHM25, tmp_path / "ramp.tif")
    output = str(tmp_path / "out.tif")
    source = DHM25 if unit == "metres" else in_feet(tmp_path / "feet.tif")
    colour({"INPUT": source, "SHADING": shading, "COLOURS": corner_table(tmp_path / "corners.png"), "Z_MIN": LOW,
            "Z_MAX": HIGH, "OUTPUT": output}, installed)
    colours, elevation = rgba(output), read(DHM25)[0]
    grey, height = (levels - 1) / 254, np.clip((elevation - LOW) / (HIGH - LOW), 0, 1)[..., None]
    c = {name: np.array(value) for name, (_, _, value) in CORNERS.items()}
    g = grey[..., None]
    expected = ((1 - g) * (1 - height) * c["bottom left"] + g * (1 - height) * c["bottom right"]
                + (1 - g) * height * c["top left"] + g * height * c["top right"])
    data = levels > 0
    assert np.abs(np.moveaxis(colours[:3], 0, -1)[data] - expected[data]).max() <= 1
    for name, (corner_grey, corner_height, value) in CORNERS.items():
        at_corner = data & (grey == corner_grey) & ((elevation <= LOW) if corner_height == 0 else (elevation >= HIGH))
        assert at_corner.sum() > 10, name
        assert (colours[:3, at_corner].T == value).all(), name
    assert (colours[3] == np.where(data, 255, 0)).all() and (colours[:, ~data] == 0).all()   # the hole clear


def test_a_png_table_and_the_same_table_as_reference_points_agree(interlaken, installed, tmp_path):
    points = np.loadtxt(SWISS, delimiter=",", comments=("#", "water", "grey"))
    greys, elevations = np.unique(points[:, 0]), np.unique(points[:, 1])
    grid = np.zeros((len(elevations), len(greys), 3))
    grid[np.searchsorted(elevations, points[:, 1]), np.searchsorted(greys, points[:, 0])] = points[:, 2:]
    nodes = np.linspace(0, 1, 101)   # hundredths: every reference point's grey and elevation is a node
    assert np.allclose(points[:, :2] * 100, np.rint(points[:, :2] * 100))
    across = np.array([[np.interp(nodes, greys, row[:, b]) for b in range(3)] for row in grid])   # (elev, 3, 101)
    table = np.array([[np.interp(nodes, elevations, across[:, b, i]) for i in range(101)] for b in range(3)])
    png = tmp_path / "swiss.png"
    gdal.Translate(str(png), gdal_array_dataset(np.rint(table.transpose(0, 2, 1)[:, ::-1]).astype(np.uint8)),
                   format="PNG")
    output = str(tmp_path / "png.tif")
    colour({"INPUT": DHM25, "SHADING": interlaken["shading"], "COLOURS": str(png), "OUTPUT": output}, installed)
    assert np.abs(rgba(output) - rgba(interlaken["swiss"])).max() <= 2


def test_water_takes_the_table_s_water_colour(installed, lakes, tmp_path):
    water_colour = (172, 208, 232)   # the water row of swiss.csv
    output = str(tmp_path / "lakes.tif")
    colour({"INPUT": INTERLAKEN, "WATER": lakes, "OUTPUT": output}, installed)
    colours = rgba(output)
    mask = gdal.GetDriverByName("MEM").Create("", colours.shape[2], colours.shape[1], 1, gdal.GDT_Byte)
    mask.SetGeoTransform(gdal.Open(output).GetGeoTransform())
    mask.SetProjection(gdal.Open(output).GetProjection())
    gdal.Rasterize(mask, lakes, burnValues=[1])
    lake = mask.ReadAsArray() == 1
    painted = (colours[:3] == np.array(water_colour)[:, None, None]).all(0)
    assert lake.sum() > 10000 and (painted == lake).all()
    assert (colours[3] == 255).all()


def test_water_as_nodata_and_the_dem_s_holes_are_clear(installed, lakes, tmp_path):
    shading, _ = ramp_shading(INTERLAKEN, tmp_path / "ramp.tif", hole=False)
    output = str(tmp_path / "lakes.tif")
    colour({"INPUT": INTERLAKEN, "SHADING": shading, "WATER": lakes, "WATER_NODATA": True, "OUTPUT": output},
           installed)
    colours = rgba(output)
    assert 10000 < (colours[3] == 0).sum() < colours[3].size / 2 and (colours[:, colours[3] == 0] == 0).all()
    source = dem("mount_st_helens_volcano_30m")
    output = str(tmp_path / "holes.tif")
    colour({"INPUT": source, "OUTPUT": output}, installed)
    elevation, dataset = read(source)
    holes = elevation == dataset.GetRasterBand(1).GetNoDataValue()
    assert holes.sum() > 1000 and (rgba(output)[3] == np.where(holes, 0, 255)).all()


BAD = {   # the file COLOURS names, its text, and the sentence, {table} its path
    "not an image": ("table.png", "grey, elevation, red, green, blue\n",
                     "COLOURS {table} cannot be read as an image: give a PNG with grey across (dark at the left) and "
                     "elevation down (high at the top), or a CSV of reference points."),
    "not a CSV": ("table.csv", b"\x89PNG\r\n\x1a\n\x00\x00",
                  "COLOURS {table} cannot be read as a CSV text file ('utf-8' codec can't decode byte 0x89 in position "
                  "0: invalid start byte): give a CSV of reference points, or a PNG."),
    "a row that does not parse": ("table.csv", "0, 0, 10, 20, 30\n0.5, high, 10, 20, 30\n",
                                  "Line 2 of COLOURS {table} does not parse (0.5, high, 10, 20, 30): each row is grey, "
                                  "elevation, red, green, blue: grey and elevation from 0 to 1, colours from 0 to 255 "
                                  "(or water, red, green, blue)."),
    "one reference point": ("table.csv", "# one\n0.5, 0.5, 10, 20, 30\n",
                            "COLOURS {table} has 1 reference point; a table needs at least two: each row is grey, "
                            "elevation, red, green, blue: grey and elevation from 0 to 1, colours from 0 to 255 (or "
                            "water, red, green, blue)."),
}


@pytest.mark.parametrize("case", BAD)
def test_a_table_that_cannot_be_read_ends_in_a_sentence_before_any_work(installed, tmp_path, out_dir, case):
    name, text, sentence = BAD[case]
    table = tmp_path / name
    table.write_bytes(text if isinstance(text, bytes) else text.encode())
    done, _ = colour({"INPUT": DHM25, "COLOURS": str(table), "OUTPUT": str(out_dir / "out.tif")}, installed,
                     check=False)
    assert done.returncode != 0 and sentence.format(table=table) in done.stdout + done.stderr
    assert os.listdir(out_dir) == []


def test_bad_ranges_and_shadings_end_in_a_sentence(interlaken, installed, tmp_path, out_dir, san_gabriel):
    elsewhere, _ = ramp_shading(san_gabriel, tmp_path / "elsewhere.tif")
    cases = [({"Z_MIN": 1500, "Z_MAX": 1000}, "Z_MIN (1500.0) must be smaller than Z_MAX (1000.0); leave both empty "
              "to use the raster's own elevation range."),
             ({"SHADING": elsewhere}, f"SHADING {elsewhere} does not overlap the DEM {DHM25}: give the shading of "
              "this DEM, or leave SHADING empty to shade the DEM in this run."),
             ({"SHADING": interlaken["swiss"]}, f"SHADING {interlaken['swiss']} has 4 bands, not the one of a grey "
              "shading: give a shading such as Neural hillshade's, or leave SHADING empty to shade in this run.")]
    for parameters, sentence in cases:
        done, _ = colour({"INPUT": DHM25, **parameters, "OUTPUT": str(out_dir / "out.tif")}, installed, check=False)
        assert done.returncode != 0 and sentence in done.stdout + done.stderr
        assert os.listdir(out_dir) == []
