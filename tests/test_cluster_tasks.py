"""The cluster's tasks (neural_hillshade_cli/cluster.py) on a Dask cluster inside this process, and the COG put
together from shaded parts (cog.py, tiff.py) on small rasters: seconds each, so that mutation testing runs
them for every mutant. tests/test_dask.py runs the command itself on a cluster of processes, and
tests/test_cog.py the COG at its real sizes."""
import concurrent.futures
import logging
import os
import re
import struct
import time

import numpy as np
import pytest
from dask.distributed import LocalCluster
from osgeo import gdal, osr
from osgeo_utils.samples.validate_cloud_optimized_geotiff import validate

from neural_hillshade_cli import cluster, cog, tiff
from neural_hillshade_cli.cluster import ClusterRun
from rasters import ROOT, overview_cells, read, rgba_levels, write_dem
from recorder import Recorder
from relief_shading_plugin.core import (ColourTable, Colouring, Report, ShadeOptions, ShadingError, Window, cut,
                                        plan_run, shade_dem)
from relief_shading_plugin.core.blocks import block_tiles
from relief_shading_plugin.core.colour import ColourWriter
from relief_shading_plugin.core.grid import Grid
from relief_shading_plugin.core.raster_io import ShadingWriter
from relief_shading_plugin.core.windows import window_grid

gdal.UseExceptions()
osr.UseExceptions()

LAMBERT = os.path.join(ROOT, "models", "analytic_lambert.onnx")
OPTIONS = ShadeOptions(tile_size=256)   # the analytic model's smallest tiles: a block shades in a fraction of a second
BLOCK = 128
HOLE = Window(128, 0, BLOCK, BLOCK)   # the terrain's cells without data: one block of the scan and of the shading
# a cluster whose workers are threads of this process, only its errors logged; its dashboard on a free
# port (None still takes 8787, and a second cluster beside the first warns)
IN_PROCESS = dict(processes=False, dashboard_address=":0", worker_dashboard_address=None, silence_logs=logging.ERROR)


@pytest.fixture(scope="module")
def in_process():
    """A Dask cluster of two workers of one thread each, in this process: its tasks run the mutated code."""
    with LocalCluster(n_workers=2, threads_per_worker=1, **IN_PROCESS) as local:
        yield local


def _hills(height, width):
    rows, cols = np.mgrid[0:height, 0:width]
    return 500 + 80 * np.sin(rows / 37) * np.cos(cols / 23) + 0.5 * rows


@pytest.fixture(scope="module")
def terrain(tmp_path_factory):
    """300 x 400 cells of hills (30 m), without data in HOLE and in a few cells elsewhere."""
    z = _hills(300, 400)
    z[HOLE.row:HOLE.row + HOLE.height, HOLE.col:HOLE.col + HOLE.width] = -9999
    z[10, 390] = z[299, 200] = -9999
    return write_dem(tmp_path_factory.mktemp("terrain") / "terrain.tif", z, nodata=-9999)


@pytest.fixture(scope="module")
def hill(tmp_path_factory):
    """160 x 256 cells of hills with data everywhere: four blocks of BLOCK cells."""
    return write_dem(tmp_path_factory.mktemp("hill") / "hill.tif", _hills(160, 256))


@pytest.fixture
def gdal_cache():
    """GDAL's block cache set to 1 MB for the test (the tasks set their own), then as it was."""
    before = gdal.GetCacheMax()
    gdal.SetCacheMax(2 ** 20)
    yield
    gdal.SetCacheMax(before)


@pytest.fixture
def small_squares(monkeypatch):
    """Squares of 1024 cells making two overviews each, and overviews down to 32 cells: every way of
    making the COG's levels, on a raster a thousand cells a side instead of nine thousand."""
    monkeypatch.setattr(cog, "SQUARE_LEVELS", 2)
    monkeypatch.setattr(cog, "SQUARE", cog.TILE << 2)
    monkeypatch.setattr(cog, "LARGEST_OVERVIEW", 32)


def _run_here(path):
    """(lowest, highest elevation, nodata cells) of a DEM, from its array."""
    z, _ = read(path)
    valid = z != -9999
    return float(z[valid].min()), float(z[valid].max()), int((~valid).sum())


def _levels(path):
    """Every level of a COG, the full resolution first."""
    dataset = gdal.Open(str(path))   # held while its band reads
    band = dataset.GetRasterBand(1)
    return [band.ReadAsArray()] + [band.GetOverview(index).ReadAsArray() for index in range(band.GetOverviewCount())]


def _one_number(pattern, lines):
    """The numbers that `pattern` captures in the one line of `lines` it matches whole."""
    found = [re.fullmatch(pattern, line) for line in lines]
    matched = [match for match in found if match]
    assert len(matched) == 1, (pattern, lines)
    return [float(number.replace(",", "")) for number in matched[0].groups()]


def _phases(fractions):
    """The progress split where it starts again, each phase's fractions."""
    phases, start = [], 0
    for index in range(1, len(fractions) + 1):
        if index == len(fractions) or fractions[index] < fractions[index - 1]:
            phases.append(fractions[start:index])
            start = index
    return phases


def test_counts_read_as_words():
    assert [cluster._count(n, "block") for n in (0, 1, 2)] == ["0 blocks", "1 block", "2 blocks"]


def test_peak_memory_is_the_processs_high_water_mark_in_megabytes():
    with open("/proc/self/status") as status:
        high_water_kb = next(int(line.split()[1]) for line in status if line.startswith("VmHWM:"))
    assert cluster._peak_rss_mb() == pytest.approx(high_water_kb / 1024, abs=2)   # the kernel counts pages lazily


def test_the_scan_on_the_cluster_finds_the_range_the_nodata_and_the_blocks_without_data(in_process, terrain):
    report = Recorder()
    started = time.perf_counter()
    with ClusterRun(BLOCK, report, scheduler=in_process.scheduler_address) as run:
        assert run.scan(terrain, 1, 300, 400) == _run_here(terrain)
    seconds = time.perf_counter() - started
    assert run.empty == {(HOLE.row, HOLE.col)}
    assert report.infos[0] == "Scanning the elevations on 2 workers."
    assert _one_number(r"Scanned 120,000 cells in (\d+\.\d) s\.", report.infos)[0] <= seconds + 0.05
    assert len(report.infos) == 2
    # the progress by cells scanned: 12 blocks of 128 x 128 cells or fewer
    sizes = sorted(block.size for block in cut(Window(0, 0, 300, 400), BLOCK))
    steps = np.diff([0.0] + report.fractions) * 120_000
    assert sorted(np.rint(steps).astype(int)) == sizes and report.fractions[-1] == 1.0
    # a block of the shading lacks data only where every block of the scan it meets does
    for window, without_data in [(HOLE, True), (Window(130, 5, 126, 100), True), (Window(127, 0, 10, 10), False),
                                 (Window(200, 100, 56, 29), False), (Window(200, 127, 10, 1), True),
                                 (Window(128, 0, 129, 128), False)]:
        assert run._without_data(window) == without_data, window


def test_a_block_task_shades_its_block_on_a_worker(in_process, hill, tmp_path, gdal_cache):
    plan = plan_run(hill, str(tmp_path / "out.tif"), LAMBERT, OPTIONS, Report(), str(tmp_path))
    block, path = Window(0, BLOCK, 160, BLOCK), str(tmp_path / "block.tif")
    with in_process.get_client() as client:
        started = time.perf_counter()
        result = client.submit(cluster._shade_task, plan, block, path, "cpu", pure=False).result()
        seconds = time.perf_counter() - started
        workers = set(client.scheduler_info()["workers"])
        assert set(result) == {"path", "tiles", "seconds", "worker", "peak_rss_mb"}
        assert result["path"] == path and gdal.Open(path).RasterXSize == BLOCK
        assert result["tiles"] == len(block_tiles(plan, block)) == 4
        assert 0 < result["seconds"] <= seconds and result["worker"] in workers
        assert 0 < result["peak_rss_mb"] <= cluster._peak_rss_mb()
        assert gdal.GetCacheMax() == cluster.GDAL_CACHE
        # a worker's messages name the command line's options
        with pytest.raises(ShadingError, match="^--device must be one of auto, cpu, gpu, not 'tpu'"):
            client.submit(cluster._shade_task, plan, block, path, "tpu", pure=False).result()


def _write_levels(path, levels, grid, projection="", metadata=None):
    """Grey levels (1 to 255; 0 is nodata) written as the core writes a shading."""
    writer = ShadingWriter(str(path), grid, projection, metadata or {})
    writer.write(Window(0, 0, *levels.shape), (levels - 1) / 254.0, levels > 0)
    writer.commit()
    return str(path)


def test_a_square_task_makes_the_squares_overviews_on_a_worker(in_process, tmp_path, gdal_cache, small_squares):
    levels = np.random.default_rng(5).integers(0, 256, (600, 700)).astype(np.uint8)
    grid = Grid(0.0, 0.0, 10.0, 10.0, 700, 600)
    parts = [(Window(0, col, 600, width), _write_levels(tmp_path / f"part_{col}.tif", levels[:, col:col + width],
                                                        window_grid(grid, Window(0, col, 600, width))))
             for col, width in ((0, 300), (300, 400))]
    [(square, meeting, whole)] = cog.squares(600, 700, parts)
    overviews = cog.overview_count(600, 700)
    for folder in ("task", "here"):
        (tmp_path / folder).mkdir()
    with in_process.get_client() as client:
        # a square's task is given the results of the blocks it reads, and waits for them only
        made = client.submit(cluster._square_task, square, meeting, whole, overviews, str(tmp_path / "task"),
                             {"tiles": 4}, {"tiles": 6}, pure=False).result()
        workers = set(client.scheduler_info()["workers"])
    here = cog.make_square(square, meeting, whole, overviews, str(tmp_path / "here"))
    assert set(made) == {"files", "sums", "counts", "worker", "peak_rss_mb"} and overviews == 5
    assert made["worker"] in workers and 0 < made["peak_rss_mb"] <= cluster._peak_rss_mb()
    assert sorted(made["files"]) == sorted(here["files"]) == [0, 1, 2], "off the tiles: the full resolution too"
    for level, path in made["files"].items():
        np.testing.assert_array_equal(read(path)[0], read(here["files"][level])[0])
    np.testing.assert_array_equal(made["sums"], here["sums"])
    np.testing.assert_array_equal(made["counts"], here["counts"])
    assert gdal.GetCacheMax() == cluster.GDAL_CACHE


def test_a_run_on_the_cluster_gives_the_cog_of_one_process(in_process, terrain, tmp_path, gdal_cache, monkeypatch):
    """Blocks of 128 cells, one of them without data; the COG (with three overviews) the same as one
    process makes, its pixels those of the core's GeoTIFF; the run's messages and progress."""
    monkeypatch.setattr(cog, "LARGEST_OVERVIEW", 64)
    report, folder = Recorder(), tmp_path / "run"
    folder.mkdir()
    started = time.perf_counter()
    with ClusterRun(BLOCK, report, "cpu", scheduler=in_process.scheduler_address) as run:
        plan = plan_run(terrain, str(tmp_path / "out.tif"), LAMBERT, OPTIONS, report, str(folder), scan=run.scan)
        blocks, made = run.shade_blocks(plan, str(folder))
        workers = set(run.client.scheduler_info()["workers"])
    seconds = time.perf_counter() - started
    shaded = [block for block in cut(plan.area, BLOCK) if block != HOLE]
    assert blocks == [(block, str(folder / f"block_{block.row}_{block.col}.tif")) for block in shaded]
    assert [square for square, _ in made] == [Window(0, 0, 300, 400)] and made[0][1]["worker"] in workers
    assert gdal.GetCacheMax() == cluster.GDAL_CACHE

    assert "Shading 11 blocks of up to 128 x 128 cells on 2 workers (1 block without data left empty)." in report.infos
    first_block = _one_number(r"The first block took (\d+\.\d) s on a worker\.", report.infos)[0]
    tiles, cells, last_block, one_process, ratio, overviews, peak = _one_number(
        r"Shaded (\d+) tiles \(([\d,]+) cells computed\) in 11 blocks in (\d+\.\d) s \(one process shades (\d+): "
        r"x(\d\.\d{3})\), the overviews in 1 square by (\d+\.\d) s; peak memory of a worker (\d+) MB\.", report.infos)
    assert tiles == sum(len(block_tiles(plan, block)) for block in shaded) and cells == tiles * 256 * 256
    assert one_process == plan.tile_count and ratio == round(tiles / one_process, 3) > 1
    assert first_block <= last_block + 0.05 and last_block <= overviews + 0.05 and overviews <= seconds + 0.05
    assert 0 < peak <= cluster._peak_rss_mb() + 1
    # progress by the cells of the blocks shaded (a square adds none), after the scan's
    scanning, shading = _phases(report.fractions)
    steps = np.rint(np.diff([0.0] + shading) * sum(block.size for block in shaded)).astype(int)
    assert sorted(steps) == sorted([block.size for block in shaded] + [0]) and scanning[-1] == shading[-1] == 1.0

    reference = cog.mosaic(plan, blocks, str(folder / "blocks.vrt"))
    parts = [(block.shifted(-plan.area.row, -plan.area.col), path) for block, path in blocks]
    cog.assemble(reference, parts, made, str(tmp_path / "cluster.tif"), str(folder), lambda fraction: None)
    alone = tmp_path / "alone"
    alone.mkdir()
    core = shade_dem(terrain, str(alone / "core.tif"), LAMBERT, OPTIONS).path
    cog.write_here(core, str(tmp_path / "one_process.tif"), str(alone), lambda fraction: None)
    ours, theirs = _levels(tmp_path / "cluster.tif"), _levels(tmp_path / "one_process.tif")
    assert len(ours) == len(theirs) == 4
    for level, pixels in enumerate(ours):
        np.testing.assert_array_equal(pixels, theirs[level])
    np.testing.assert_array_equal(ours[0], read(core)[0])
    np.testing.assert_array_equal(read(reference)[0], read(core)[0])
    cluster_cog, core_tif = gdal.Open(str(tmp_path / "cluster.tif")), gdal.Open(core)
    assert cluster_cog.GetGeoTransform() == core_tif.GetGeoTransform()
    assert cluster_cog.GetMetadata() == core_tif.GetMetadata()


def test_without_a_block_size_the_blocks_follow_the_tile_lattice(terrain, tmp_path):
    """Light from 200 degrees: two blocks for two workers, which shade 11 tiles where one process shades 8."""
    plan = plan_run(terrain, str(tmp_path / "out.tif"), LAMBERT, ShadeOptions(tile_size=256, azimuth=200.0),
                    Report(), str(tmp_path))
    blocks, described = ClusterRun(None, Report())._blocks(plan, 2)
    assert blocks == [Window(0, 0, 300, 256), Window(0, 256, 300, 144)]
    assert described == "along the tile lattice, up to 300 x 256 cells (11 tiles where one process shades 8: x1.375)"


@pytest.fixture
def flaky_corner(monkeypatch):
    """The block at the raster's corner fails its first `failures` tries, as a flaky disk would: returns
    a function that sets failures and returns the tries made."""
    tries, failing, shade_area = [], [0], cluster.shade_area

    def flaky(plan, model, area, path, **options):
        if (area.row, area.col) == (0, 0) and len(tries) < failing[0]:
            tries.append(path)
            raise OSError(f"the disk went away (try {len(tries)})")
        return shade_area(plan, model, area, path, **options)

    monkeypatch.setattr(cluster, "shade_area", flaky)

    def fail(failures):
        failing[0] = failures
        return tries
    return fail


def test_a_block_that_fails_twice_is_shaded_on_its_third_try(in_process, hill, tmp_path, flaky_corner):
    tries = flaky_corner(2)
    with ClusterRun(BLOCK, Report(), scheduler=in_process.scheduler_address) as run:
        plan = plan_run(hill, str(tmp_path / "out.tif"), LAMBERT, OPTIONS, Report(), str(tmp_path), scan=run.scan)
        blocks, _ = run.shade_blocks(plan, str(tmp_path))
    assert len(tries) == 2 and [block for block, _ in blocks] == cut(Window(0, 0, 160, 256), BLOCK)
    assert all(gdal.Open(path).RasterXSize == block.width for block, path in blocks)


def test_a_block_that_fails_three_times_fails_the_run_and_cancels_its_tasks(in_process, hill, tmp_path, flaky_corner):
    tries = flaky_corner(3)
    with ClusterRun(BLOCK, Report(), scheduler=in_process.scheduler_address) as run:
        plan = plan_run(hill, str(tmp_path / "out.tif"), LAMBERT, OPTIONS, Report(), str(tmp_path), scan=run.scan)
        with pytest.raises(OSError, match=r"^the disk went away \(try 3\)$") as failure:
            run.shade_blocks(plan, str(tmp_path))
        deadline = time.monotonic() + 10
        while any(run.run in str(key) for key in in_process.scheduler.tasks) and time.monotonic() < deadline:
            time.sleep(0.05)
        left = [key for key in in_process.scheduler.tasks if run.run in str(key)]
    assert left == [] and len(tries) == 3, "no task of the run is left on the cluster, while its futures are held"
    assert failure.value.args


def test_a_run_waits_for_a_worker_to_join_the_scheduler():
    report = Recorder()
    with LocalCluster(n_workers=0, threads_per_worker=1, **IN_PROCESS) as empty, \
            ClusterRun(None, report, scheduler=empty.scheduler_address) as run, \
            concurrent.futures.ThreadPoolExecutor(1) as pool:
        assert run.client.scheduler_info()["workers"] == {}
        joined = pool.submit(run.workers)
        deadline = time.monotonic() + 10
        while not report.infos and time.monotonic() < deadline:
            time.sleep(0.05)
        assert report.infos == ["Waiting for a worker to join the scheduler."] and not joined.done()
        empty.scale(1)
        assert joined.result(timeout=30) == 1


def test_the_mosaic_puts_each_block_at_its_cells_of_the_area(terrain, tmp_path):
    """An extent from row 20 and column 30; the blocks' files in a folder whose name XML must escape."""
    x0, dx, _, y0, _, dy = gdal.Open(terrain).GetGeoTransform()
    extent = (x0 + 30 * dx, y0 + 280 * dy, x0 + 390 * dx, y0 + 20 * dy)
    plan = plan_run(terrain, str(tmp_path / "out.tif"), LAMBERT, ShadeOptions(tile_size=256, extent=extent), Report(),
                    str(tmp_path))
    assert plan.area == Window(20, 30, 260, 360)
    levels = np.random.default_rng(3).integers(0, 256, (260, 360)).astype(np.uint8)
    folder = tmp_path / "blocks & <parts>"
    folder.mkdir()
    blocks = [(block, _write_levels(folder / f"{block.row}_{block.col}.tif",
                                    levels[block.row - 20:block.row - 20 + block.height,
                                           block.col - 30:block.col - 30 + block.width],
                                    plan.area_grid(block), plan.projection, plan.metadata))
              for block in cut(plan.area, 200)]
    mosaic, dataset = read(cog.mosaic(plan, blocks, str(tmp_path / "blocks.vrt")))
    np.testing.assert_array_equal(mosaic, levels)
    assert dataset.GetGeoTransform() == (x0 + 30 * dx, dx, 0.0, y0 + 20 * dy, 0.0, dy)
    assert dataset.GetSpatialRef().IsSame(gdal.Open(terrain).GetSpatialRef())
    assert dataset.GetMetadata() == plan.metadata and plan.metadata
    band = dataset.GetRasterBand(1)
    assert (band.DataType, band.GetNoDataValue(), band.GetDescription(), band.GetColorInterpretation()) == \
        (gdal.GDT_Byte, 0, "shading", gdal.GCI_GrayIndex)


SHAPE = (1300, 1100)   # rows, columns of the COG tests: six overviews with small squares, four from their sums
GRID = Grid(2600000.0, 1200000.0, 10.0, 10.0, SHAPE[1], SHAPE[0])
GRID_PROJECTION = osr.SpatialReference()
GRID_PROJECTION.ImportFromEPSG(2056)
GRID_PROJECTION = GRID_PROJECTION.ExportToWkt()
METADATA = {"TIFFTAG_SOFTWARE": "Neural Hillshade", "NEURAL_HILLSHADE_AZIMUTH": "315"}


@pytest.fixture(scope="module")
def grey_levels():
    """A shading's grey levels: noise, without data in a strip, a rectangle and one cell in twenty."""
    rng = np.random.default_rng(11)
    levels = rng.integers(1, 256, SHAPE, dtype=np.uint8)
    levels[:, 500:530] = levels[700:1000, 100:400] = 0
    levels.flat[rng.choice(levels.size, levels.size // 20)] = 0
    return levels


def _grey_part(path, levels, part):
    return _write_levels(path, levels, window_grid(GRID, part))


def _parts(levels, seams, folder, big, write=_grey_part):
    """The shading cut at rows and columns `seams` into four parts, [(Window, file)], each written as the
    core writes one (`write`: the grey shading, or the colour relief; as a BigTIFF where `big`)."""
    (row, col), (height, width) = seams, levels.shape
    parts = []
    for top, bottom in ((0, row), (row, height)):
        for left, right in ((0, col), (col, width)):
            part = Window(top, left, bottom - top, right - left)
            path = write(folder / f"part_{top}_{left}.tif", levels[top:bottom, left:right], part)
            if big:
                path = gdal.Translate(path.replace(".tif", "_big.tif"), path, creationOptions=cog.PART_OPTIONS[:-1]
                                      + ["BIGTIFF=YES"]).GetDescription()
            parts.append((part, path))
    return parts


@pytest.mark.parametrize("seams, missing, big_parts, big_cog", [
    (None, False, False, False), ((512, 768), False, False, False), ((700, 300), False, False, False),
    ((700, 300), True, False, False), ((512, 768), False, True, True), ((700, 300), False, True, False)],
    ids=["one-part", "on-the-tiles", "off-the-tiles", "a-part-missing", "bigtiff-parts-and-cog", "bigtiff-parts"])
def test_the_cogs_levels_are_the_means_of_the_cells_with_data(grey_levels, tmp_path, small_squares, monkeypatch, seams,
                                                             missing, big_parts, big_cog):
    """One part (the shading of one process) or four, their seams on the COG's tiles (whose bytes the COG
    copies) or off them (where the squares make the tiles), one of them missing (no data there)."""
    monkeypatch.setattr(tiff, "CLASSIC_LIMIT", 0 if big_cog else tiff.CLASSIC_LIMIT)
    asked = []
    monkeypatch.setattr(cog, "check_free_space", lambda folder, size, what: asked.append((size, what)))
    whole = _write_levels(tmp_path / "whole.tif", grey_levels, GRID, GRID_PROJECTION, METADATA)
    output, fractions, expected = tmp_path / "cog.tif", [], grey_levels.copy()
    if seams is None:
        cog.write_here(whole, str(output), str(tmp_path), fractions.append)
    else:
        parts = _parts(grey_levels, seams, tmp_path, big_parts)
        if missing:
            parts.pop()
            expected[seams[0]:, seams[1]:] = 0
        overviews = cog.overview_count(*SHAPE)
        made = [(square, cog.make_square(square, meeting, whole_tiles, overviews, str(tmp_path)))
                for square, meeting, whole_tiles in cog.squares(*SHAPE, parts)]
        cog.assemble(whole, parts, made, str(output), str(tmp_path), fractions.append)
    assert validate(str(output), full_check=True)[:2] == ([], [])
    ours, theirs = gdal.Open(str(output)), gdal.Open(whole)
    assert ours.GetMetadata("IMAGE_STRUCTURE")["LAYOUT"] == "COG"
    assert (ours.GetGeoTransform(), ours.GetMetadata(), ours.GetRasterBand(1).GetNoDataValue()) == \
        (theirs.GetGeoTransform(), theirs.GetMetadata(), 0) and METADATA.items() <= ours.GetMetadata().items()
    assert ours.GetSpatialRef().IsSame(theirs.GetSpatialRef())
    assert ours.GetRasterBand(1).GetDescription() == "shading"
    levels = _levels(output)
    assert len(levels) == 7
    for level, pixels in enumerate(levels):
        np.testing.assert_array_equal(pixels, overview_cells(expected, level), err_msg=f"level {level}")
    with open(output, "rb") as written:
        assert written.read(4) == (b"II+\0" if big_cog else b"II*\0")
        data = written.read()
    # the disk is asked for the tiles' bytes, from the smallest overview's first tile (led by its size) on
    smallest = ours.GetRasterBand(1).GetOverview(5)
    first_tile = int(smallest.GetMetadataItem("BLOCK_OFFSET_0_0", "TIFF")) - 4
    assert asked == [(os.path.getsize(output) - first_tile, "the Cloud-Optimized GeoTIFF")]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0
    if seams == (512, 768):   # on the tiles: every tile of every part copied byte for byte
        for _, path in parts:
            offsets, counts, _ = tiff.tile_spans(path)
            with open(path, "rb") as part:
                for offset, count in zip(offsets, counts):
                    part.seek(int(offset))
                    assert part.read(int(count)) in data


class _Slope:
    """Elevations of the grid's cells that rise by a metre a row and a column."""

    def read(self, row, col, rows, cols):
        return np.add.outer(np.arange(row, row + rows), np.arange(col, col + cols)).astype(np.float32)


# black up to the middle grey: cells with data whose colours are 0; towards white, red rising with the
# grey, green and blue with elevation
BLACK_SHADOWS = ColourTable("black_shadows", np.array([0.0, 0.5, 1.0]), np.array([0.0, 1.0]),
                            np.array([[[0, 0, 0], [0, 0, 0], [255, 0, 128]], [[0, 0, 0], [0, 0, 0], [255, 255, 255]]],
                                     float))


def _colour_part(path, levels, part, projection="", metadata=None):
    """The colour relief of grey levels at `part` of GRID in BLACK_SHADOWS, written as the core writes it (RGBA)."""
    colouring = Colouring(BLACK_SHADOWS, (0, sum(SHAPE)))
    writer = ColourWriter(str(path), window_grid(GRID, part), projection, metadata or {}, colouring, _Slope(),
                          origin=(part.row, part.col))
    writer.write_levels(Window(0, 0, *levels.shape), levels, levels > 0)
    writer.commit()
    return str(path)


@pytest.mark.parametrize("seams, missing", [(None, False), ((512, 768), False), ((700, 300), True)],
                         ids=["one-part", "on-the-tiles", "off-the-tiles-a-part-missing"])
def test_an_rgba_cogs_levels_are_the_means_of_the_colours_with_data(grey_levels, tmp_path, small_squares, seams,
                                                                   missing):
    """The colour relief: every band's overview cells the means of the colours under them whose alpha says
    data (not darkened by transparent black at the edges of no data), made in squares as the grey ones."""
    whole = _colour_part(tmp_path / "whole.tif", grey_levels, Window(0, 0, *SHAPE), GRID_PROJECTION, METADATA)
    output, expected = tmp_path / "cog.tif", gdal.Open(whole).ReadAsArray()
    if seams is None:
        cog.write_here(whole, str(output), str(tmp_path), lambda fraction: None)
    else:
        parts = _parts(grey_levels, seams, tmp_path, False, _colour_part)
        if missing:
            parts.pop()
            expected[:, seams[0]:, seams[1]:] = 0
        overviews = cog.overview_count(*SHAPE)
        made = [(square, cog.make_square(square, meeting, whole_tiles, overviews, str(tmp_path), cog.RGBA))
                for square, meeting, whole_tiles in cog.squares(*SHAPE, parts)]
        cog.assemble(whole, parts, made, str(output), str(tmp_path), lambda fraction: None)
    assert validate(str(output), full_check=True)[:2] == ([], [])
    ours = gdal.Open(str(output))
    assert ours.GetMetadata() == gdal.Open(whole).GetMetadata() and METADATA.items() <= ours.GetMetadata().items()
    assert [ours.GetRasterBand(number).GetColorInterpretation() for number in range(1, 5)] == [
        gdal.GCI_RedBand, gdal.GCI_GreenBand, gdal.GCI_BlueBand, gdal.GCI_AlphaBand]
    levels = rgba_levels(output)
    assert len(levels) == 7
    for level, pixels in enumerate(levels):
        np.testing.assert_array_equal(pixels, overview_cells(expected, level, expected[3] > 0),
                                      err_msg=f"level {level}")
    assert set(np.unique(levels[3][3])) == {0, 255}, "a cell with data under it is opaque"
    assert ((expected[:3] == 0).all(0) & (expected[3] == 255)).sum() > 1000, "black cells with data"


@pytest.mark.parametrize("options", [["BLOCKXSIZE=512", "BLOCKYSIZE=512"], ["COMPRESS=LZW"], ["PREDICTOR=1"]],
                         ids=["512-cell-tiles", "lzw", "no-predictor"])
def test_a_part_tiled_or_compressed_otherwise_is_refused(grey_levels, tmp_path, options):
    shading = _write_levels(tmp_path / "shading.tif", grey_levels[:600, :700], window_grid(GRID, Window(0, 0, 600, 700)))
    keys = {option.split("=")[0] for option in options}
    other = gdal.Translate(str(tmp_path / "other.tif"), shading, creationOptions=options + [
        option for option in cog.PART_OPTIONS if option.split("=")[0] not in keys]).GetDescription()
    with pytest.raises(RuntimeError, match=re.escape(f"{other} is not tiled and compressed as the Cloud-Optimized "
                                                     "GeoTIFF is (256-cell tiles, DEFLATE with the horizontal predictor)")):
        cog.write_here(other, str(tmp_path / "cog.tif"), str(tmp_path), lambda fraction: None)


def test_a_big_endian_tiff_is_refused(tmp_path):
    path = tmp_path / "big_endian.tif"
    gdal.GetDriverByName("GTiff").Create(str(path), 10, 10, 1, gdal.GDT_Byte, ["ENDIANNESS=BIG"]).FlushCache()
    with pytest.raises(ValueError, match="is not a little-endian TIFF"):
        tiff.read_ifds(str(path))


def test_a_file_that_ends_before_its_tile_fails_the_cog(grey_levels, tmp_path):
    part = _write_levels(tmp_path / "part.tif", grey_levels[:256, :256], window_grid(GRID, Window(0, 0, 256, 256)))
    end = os.path.getsize(part)
    with pytest.raises(OSError, match=f"{re.escape(part)} ends before its tile at byte {end - 10}"):
        tiff.write_cog(str(tmp_path / "cog.tif"), {}, {}, [(256, 256, [(part, end - 10, 100)])], 256)
