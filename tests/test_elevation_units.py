"""Elevations in feet, as many county and state LiDAR DEMs give them: a DEM that names its unit (its band's
unit, or its vertical CRS's) shades as the same DEM in metres, Z_FACTOR converts one that does not, and a
unit the shading does not know ends in one sentence; through the core, qgis_process and the command line.
The DEM: a piece of the San Gabriel Mountains in California's state plane, EPSG:2229 (US survey feet)."""
import numpy as np
import pytest
from osgeo import gdal

from command_line import bad, cli
from qgis_run import shade as shade_from_the_shell
from rasters import INTERLAKEN, crop_dem, read
from relief_shading_plugin.core import ShadeOptions, ShadingError, shade_dem
from relief_shading_plugin.core.elevation_unit import US_SURVEY_FOOT, unit_named
from shading import NETWORK, shade_dem_and_read

gdal.UseExceptions()
NODATA = -9999
LEVELS = 1   # grey levels at most between the DEM in feet and in metres (before: 47, 14.8 on average)
UNKNOWN = ("The DEM gives its elevations in 'furlong', a unit the shading does not know: set the band's unit to "
           "m, ft or ftUS (e.g. gdal_edit.py -units ftUS DEM.tif), or give {z_factor}, the metres that one of "
           "its units makes (0.3048 for feet).")


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("feet")


@pytest.fixture(scope="module")
def in_metres(san_gabriel, folder):
    """The piece in EPSG:2229 on cells of 100 ft, its elevations in metres, nodata in its corners."""
    piece = crop_dem(san_gabriel, folder / "piece.tif", 400, 150, 300, 300)
    path = str(folder / "metres.tif")
    gdal.Warp(path, piece, dstSRS="EPSG:2229", xRes=100, yRes=100, resampleAlg="cubic",
              outputType=gdal.GDT_Float32, dstNodata=NODATA)
    return path


@pytest.fixture(scope="module")
def metres_shading(in_metres, tmp_path_factory):
    """The shading of the DEM in metres, its file closed (a dataset kept past its module crashes GDAL)."""
    return shade_dem_and_read(in_metres, NETWORK, tmp_path_factory.mktemp("metres"))._replace(dataset=None)


def in_feet(in_metres, path, unit="ftUS", vertical_crs=None, foot=US_SURVEY_FOOT):
    """The DEM with its elevations in feet of `foot` metres and its band's unit `unit`; with `vertical_crs`
    (a compound CRS), a VRT of it in that CRS, which keeps the band's unit empty (a GeoTIFF fills it in
    from the vertical CRS)."""
    copy = gdal.GetDriverByName("GTiff").CreateCopy(str(path), gdal.Open(in_metres))
    band = copy.GetRasterBand(1)
    elevations = band.ReadAsArray()
    elevations[elevations != NODATA] /= foot
    band.WriteArray(elevations)
    band.SetUnitType(unit)
    copy = None
    if vertical_crs is not None:
        gdal.Translate(str(path) + ".vrt", str(path), format="VRT", outputSRS=vertical_crs)
        return str(path) + ".vrt"
    return str(path)


def assert_as_in_metres(levels, metres_shading):
    assert np.array_equal(levels == 0, metres_shading.levels == 0), "nodata where the DEM in metres has it"
    assert np.abs(levels - metres_shading.levels).max() <= LEVELS


@pytest.mark.parametrize("unit, vertical_crs, said", [
    ("ftUS", None, "US survey feet (band unit 'ftUS')"),
    ("US survey foot", None, "US survey feet (band unit 'US survey foot')"),
    ("", "EPSG:2229+6360", "US survey feet (the vertical CRS's unit 'US survey foot')")])
def test_a_dem_that_names_its_unit_shades_as_in_metres(in_metres, metres_shading, folder, tmp_path, unit,
                                                       vertical_crs, said):
    feet = in_feet(in_metres, folder / f"feet_{len(unit)}.tif", unit, vertical_crs)
    shading = shade_dem_and_read(feet, NETWORK, tmp_path)
    assert_as_in_metres(shading.levels, metres_shading)
    converted = [line for line in shading.report.infos if line.startswith("Elevations in")]
    assert converted and converted[0].startswith(f"Elevations in {said}, converted to metres: ")
    assert shading.result.z_range == pytest.approx(metres_shading.result.z_range, rel=1e-5)   # metres, as the K range


def test_water_levels_are_metres(lakes, tmp_path):
    """Lake Thun and Lake Brienz on the Interlaken DEM in international feet: the same levels and shading."""
    metres = shade_dem_and_read(INTERLAKEN, NETWORK, tmp_path, "metres", water=lakes)
    feet = in_feet(INTERLAKEN, tmp_path / "interlaken_ft.tif", "ft", foot=0.3048)
    shading = shade_dem_and_read(feet, NETWORK, tmp_path, "feet", water=lakes)
    levels = [[line for line in run.report.infos if line.startswith("Water: ")] for run in (metres, shading)]
    assert levels[0] and levels[0] == levels[1] and "level (555." in levels[0][0]   # metres, not 1824 ft
    assert_as_in_metres(shading.levels, metres)


@pytest.mark.parametrize("unit", ["", "m", "furlong"], ids=["none", "wrong", "unknown"])
def test_z_factor_converts_a_dem_in_feet_whatever_its_band_says(in_metres, metres_shading, folder, tmp_path, unit):
    feet = in_feet(in_metres, folder / f"z_factor_{unit}.tif", unit)
    shading = shade_dem_and_read(feet, NETWORK, tmp_path, z_factor=0.3048006096)
    assert_as_in_metres(shading.levels, metres_shading)
    assert any(line.startswith("Elevations times Z_FACTOR 0.304801") for line in shading.report.infos)


def test_a_unit_it_does_not_know_ends_in_one_sentence(in_metres, folder, out_dir):
    feet = in_feet(in_metres, folder / "furlong.tif", "furlong")
    with pytest.raises(ShadingError) as raised:
        shade_dem(feet, str(out_dir / "out.tif"), NETWORK)
    assert str(raised.value) == UNKNOWN.format(z_factor="Z_FACTOR")
    assert not (out_dir / "out.tif").exists()
    bad([feet, out_dir / "out.tif"], UNKNOWN.format(z_factor="--z-factor"), out_dir)


def test_a_z_factor_that_is_no_unit_is_refused(in_metres, out_dir):
    with pytest.raises(ShadingError, match="Z_FACTOR must lie between 0.001 and 1000, not 0"):
        shade_dem(in_metres, str(out_dir / "out.tif"), NETWORK, ShadeOptions(z_factor=0))
    bad(["--z-factor", "0", in_metres, out_dir / "out.tif"], "0 is out of range: give from 0.001 to 1000", out_dir)


@pytest.mark.parametrize("spelling, words", [
    ("m", "metres"), ("Metre", "metres"), ("meters", "metres"), ("metres above sea level", "metres"),
    ("m a.s.l.", "metres"), ("ft", "feet"), ("Foot", "feet"), ("feet", "feet"), ("foot (international)", "feet"),
    ("ftUS", "US survey feet"), ("US survey foot", "US survey feet"), ("U.S. survey feet", "US survey feet"),
    ("foot_us", "US survey feet"), ("US-ft", "US survey feet"), ("cm", "centimetres"), ("furlong", None),
    ("us", None)])
def test_units_are_read_generously(spelling, words):
    assert (unit_named(spelling) or (None,))[0] == words


def test_z_factor_from_qgis_process(installed, in_metres, metres_shading, folder, tmp_path):
    feet, output = in_feet(in_metres, folder / "shell.tif", ""), str(tmp_path / "out.tif")
    _, results = shade_from_the_shell({"INPUT": feet, "Z_FACTOR": 0.3048006096, "OUTPUT": output}, *installed)
    assert_as_in_metres(read(output)[0].astype(float), metres_shading)
    assert "Elevations times Z_FACTOR 0.304801" in "\n".join(results["log"]["info"])


def test_z_factor_from_the_command_line(in_metres, metres_shading, folder, out_dir):
    feet = in_feet(in_metres, folder / "command.tif", "")
    done = cli("--z-factor", "0.3048006096", feet, out_dir / "out.tif")
    assert done.returncode == 0, done.stderr
    assert "Elevations times --z-factor 0.304801, taken as metres: " in done.stdout
    assert_as_in_metres(read(out_dir / "out.tif")[0].astype(float), metres_shading)
