"""The COG put together from shaded parts (neural_hillshade_cli/cog.py, tiff.py): GDAL's validator passes it,
GDAL reads it as LAYOUT=COG, and its pixels at every level are the same however the shading was split."""
import numpy as np
import pytest
from osgeo import gdal, osr
from osgeo_utils.samples.validate_cloud_optimized_geotiff import validate

from neural_hillshade_cli import cog, tiff
from relief_shading_plugin.core import Window

gdal.UseExceptions()
osr.UseExceptions()

CORE_WRITER = ["TILED=YES", "COMPRESS=DEFLATE", "ZLEVEL=1", "PREDICTOR=2"]   # raster_io.ShadingWriter's


def _shading(path, values, geotransform=(2600000.0, 10.0, 0.0, 1200000.0, 0.0, -10.0)):
    """An 8-bit shading written as the core writes one."""
    dataset = gdal.GetDriverByName("GTiff").Create(str(path), values.shape[1], values.shape[0], 1, gdal.GDT_Byte,
                                                   CORE_WRITER)
    dataset.SetGeoTransform(geotransform)
    srs = osr.SpatialReference()
    srs.ImportFromEPSG(2056)
    dataset.SetProjection(srs.ExportToWkt())
    dataset.SetMetadata({"TIFFTAG_SOFTWARE": "Neural Hillshade", "TIFFTAG_COPYRIGHT": "a model's attribution",
                         "NEURAL_HILLSHADE_AZIMUTH": "315"})
    band = dataset.GetRasterBand(1)
    band.SetNoDataValue(0)
    band.SetColorInterpretation(gdal.GCI_GrayIndex)
    band.SetDescription("shading")
    band.WriteArray(values)
    band = dataset = None
    return str(path)


@pytest.fixture(scope="module")
def values():
    """9000 x 1300 grey levels with nodata: a strip, a block and scattered cells (5 overviews, the last from the squares' sums)."""
    grey = np.random.default_rng(7).integers(1, 256, (9000, 1300)).astype(np.uint8)
    grey[:, 100:160] = 0
    grey[4000:5000, 300:1000] = 0
    grey[np.random.default_rng(8).random(grey.shape) < 0.05] = 0
    return grey


def _means(values, level):
    """The overview cells at `level`: the rounded mean of the cells with data under each (2^level cells
    a side, fewer at the right and bottom edges)."""
    side = 2 ** level
    rows, cols = -(-values.shape[0] // side), -(-values.shape[1] // side)
    padded = np.zeros((rows * side, cols * side), np.int64)
    padded[:values.shape[0], :values.shape[1]] = values
    sums = padded.reshape(rows, side, cols, side).sum(axis=(1, 3))
    counts = (padded > 0).reshape(rows, side, cols, side).sum(axis=(1, 3))
    return np.where(counts > 0, np.floor(sums / np.maximum(counts, 1) + 0.5), 0)


def _levels(path):
    dataset = gdal.Open(str(path))
    band = dataset.GetRasterBand(1)
    return [band.ReadAsArray()] + [band.GetOverview(i).ReadAsArray() for i in range(band.GetOverviewCount())]


def _check(path, reference):
    assert validate(str(path), full_check=True)[:2] == ([], [])
    ours, theirs = gdal.Open(str(path)), gdal.Open(reference)
    assert ours.GetMetadata("IMAGE_STRUCTURE")["LAYOUT"] == "COG"
    assert ours.GetMetadata() == theirs.GetMetadata() and ours.GetGeoTransform() == theirs.GetGeoTransform()
    assert ours.GetSpatialRef().IsSame(theirs.GetSpatialRef())
    assert ours.GetRasterBand(1).GetNoDataValue() == 0 and ours.GetRasterBand(1).GetDescription() == "shading"


def test_one_part_gives_a_cog_whose_overviews_are_means_of_the_cells_with_data(values, tmp_path):
    whole = _shading(tmp_path / "whole.tif", values)
    cog.write_here(whole, str(tmp_path / "out.tif"), str(tmp_path), lambda fraction: None)
    _check(tmp_path / "out.tif", whole)
    levels = _levels(tmp_path / "out.tif")
    assert len(levels) == 1 + cog.overview_count(*values.shape) == 6 and max(levels[-1].shape) <= 512
    for level, pixels in enumerate(levels):
        np.testing.assert_array_equal(pixels, _means(values, level))


@pytest.mark.parametrize("seams", [(4096, 512), (3000, 700)], ids=["on-the-tiles", "off-the-tiles"])
def test_parts_on_or_off_the_tiles_give_the_same_cog(values, tmp_path, seams):
    """Four parts cut at rows seams[0] and columns seams[1]: on the tiles, their tiles are copied; off
    them, the squares make the tiles across the seams. Either way, every level as from one part."""
    row, col = seams
    height, width = values.shape
    parts = []
    for top, bottom in ((0, row), (row, height)):
        for left, right in ((0, col), (col, width)):
            path = _shading(tmp_path / f"part_{top}_{left}.tif", values[top:bottom, left:right])
            parts.append((Window(top, left, bottom - top, right - left), path))
    whole = _shading(tmp_path / "whole.tif", values)
    made = [(square, cog.make_square(square, meeting, whole_tiles, cog.overview_count(height, width), str(tmp_path)))
            for square, meeting, whole_tiles in cog.squares(height, width, parts)]
    assert any(whole_tiles for _, _, whole_tiles in cog.squares(height, width, parts)) == (seams == (3000, 700))
    cog.assemble(whole, parts, made, str(tmp_path / "out.tif"), str(tmp_path), lambda fraction: None)
    _check(tmp_path / "out.tif", whole)
    for level, pixels in enumerate(_levels(tmp_path / "out.tif")):
        np.testing.assert_array_equal(pixels, _means(values, level))
    offsets, counts, _ = tiff.tile_spans(parts[3][1])
    with open(parts[3][1], "rb") as part, open(tmp_path / "out.tif", "rb") as out:
        part.seek(int(offsets[-1]))
        copied = part.read(int(counts[-1])) in out.read()
    assert copied == (seams == (4096, 512)), "the last tile of the last part, byte for byte where on the tiles"


def test_a_bigtiff_when_the_tiles_pass_4_gb(values, tmp_path, monkeypatch):
    monkeypatch.setattr(tiff, "CLASSIC_LIMIT", 0)
    whole = _shading(tmp_path / "whole.tif", values[:3000, :900])
    cog.write_here(whole, str(tmp_path / "out.tif"), str(tmp_path), lambda fraction: None)
    with open(tmp_path / "out.tif", "rb") as out:
        assert out.read(4) == b"II+\0"
    _check(tmp_path / "out.tif", whole)
    np.testing.assert_array_equal(_levels(tmp_path / "out.tif")[2], _means(values[:3000, :900], 2))
