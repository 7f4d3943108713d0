"""Colour tables read as the core reads them: reference points filled by inverse-distance weighting,
CSV's header, comments and water row, palette and grey PNGs, and the sentences of tables that cannot be."""
import numpy as np
import pytest
from osgeo import gdal

from relief_shading_plugin.core import ShadingError, load_colour_table, shipped_colour_tables

gdal.UseExceptions()

RED, BLUE = (200, 40, 30), (20, 60, 220)
NODES = 129   # lookup(NODES) puts its elevations on the nodes of the table that IDW fills


def written(path, text):
    path.write_text(text, encoding="utf-8-sig")   # with a byte-order mark, as spreadsheets save CSV
    return str(path)


def at(table, grey_level, elevation_step):
    return table.lookup(NODES)[elevation_step, grey_level, :3].astype(int)


def test_scattered_reference_points_fill_the_table_by_inverse_distance_weighting(tmp_path):
    table = load_colour_table(written(tmp_path / "two.csv", "grey, elevation, red, green, blue\n"
                                      f"0, 0, {', '.join(map(str, RED))}\n1, 1, {', '.join(map(str, BLUE))}\n"))
    assert table.name == "two" and table.water is None
    np.testing.assert_array_equal(at(table, 1, 0), RED)            # grey 0, elevation 0: the point itself
    np.testing.assert_array_equal(at(table, 255, NODES - 1), BLUE)
    middle = np.rint((np.array(RED) + BLUE) / 2)
    np.testing.assert_array_equal(at(table, 128, 64), middle)      # as far from both
    np.testing.assert_array_equal(at(table, 255, 0), middle)
    near_red = 1 / (0.5 ** 2 + 0.25 ** 2), 1 / (0.5 ** 2 + 0.75 ** 2)   # grey 0.5, elevation 0.25: 1 / distance²
    expected = (near_red[0] * np.array(RED) + near_red[1] * np.array(BLUE)) / sum(near_red)
    assert np.abs(at(table, 128, 32) - expected).max() <= 0.5


def test_comments_and_the_water_row(tmp_path):
    table = load_colour_table(written(tmp_path / "t.csv", "# a table\n0, 0.5, 0, 0, 0  # dark\n1, 0.5, 255, 255, "
                                      "255\nwater, 10, 20, 30\n"))
    assert table.water == (10, 20, 30) and table.elevations.tolist() == [0.5]   # a grid: one elevation, two greys
    np.testing.assert_array_equal(at(table, 128, 100), [128, 128, 128])


def test_grey_gives_each_grey_level_its_own_byte():
    lookup = load_colour_table("grey").lookup()
    assert set(shipped_colour_tables()) == {"grey", "hypsometric", "swiss"}
    assert (lookup[:, :, :3] == np.arange(256)[None, :, None]).all() and (lookup[:, 0, 3] == 0).all()


@pytest.mark.parametrize("kind", ["palette", "grey"])
def test_palette_and_grey_images_read_as_their_colours(tmp_path, kind):
    image = gdal.GetDriverByName("MEM").Create("", 2, 2, 1, gdal.GDT_Byte)
    image.GetRasterBand(1).WriteArray(np.array([[0, 1], [1, 0]], np.uint8) * (1 if kind == "palette" else 200))
    if kind == "palette":
        palette = gdal.ColorTable()
        palette.SetColorEntry(0, (*RED, 255))
        palette.SetColorEntry(1, (*BLUE, 255))
        image.GetRasterBand(1).SetColorTable(palette)
    path = str(tmp_path / "t.png")
    gdal.Translate(path, image, format="PNG")
    low_left = at(load_colour_table(path), 1, 0)   # the image's bottom-left pixel
    np.testing.assert_array_equal(low_left, BLUE if kind == "palette" else [200] * 3)


@pytest.mark.parametrize("text, sentence", [
    ("0, 0, 1, 2, 3\n0, 0, 4, 5, 6\n", "COLOURS {path} has two reference points at one grey and elevation"),
    ("0, 0, 1, 2, 3\n1, 1, 4, 5, 300\n", "Line 2 of COLOURS {path} does not parse (1, 1, 4, 5, 300)"),
    ("0, 0, 1, 2, 3\n1, 1, 4, 5\n", "Line 2 of COLOURS {path} does not parse (1, 1, 4, 5)"),
    ("water, 1, 2, 3\n0, 0, 1, 2, 3\n", "COLOURS {path} has 1 reference point; a table needs at least two")])
def test_tables_that_cannot_be_say_why(tmp_path, text, sentence):
    path = written(tmp_path / "t.csv", text)
    with pytest.raises(ShadingError) as error:
        load_colour_table(path)
    assert str(error.value).startswith(sentence.format(path=path))


def test_a_name_that_is_neither_a_table_nor_a_file(tmp_path):
    with pytest.raises(ShadingError, match=r"^COLOURS swis is neither a shipped colour table \(grey, hypsometric, "
                                           r"swiss\) nor a file"):
        load_colour_table("swis")


def test_a_table_is_read_once_per_version_of_its_file(tmp_path):
    """The live view reads its table for every view: the same file gives the same table (whose look-up
    table is then made once), the file rewritten its new colours."""
    path = written(tmp_path / "t.csv", f"0, 0, {', '.join(map(str, RED))}\n1, 1, {', '.join(map(str, BLUE))}\n")
    table = load_colour_table(path)
    assert load_colour_table(path) is table and load_colour_table("swiss") is load_colour_table("swiss")
    written(tmp_path / "t.csv", f"0, 0, {', '.join(map(str, BLUE))}\n1, 1, {', '.join(map(str, RED))}\n# swapped\n")
    np.testing.assert_array_equal(at(load_colour_table(path), 1, 0), BLUE)
