"""`neural-hillshade` on a real Dask cluster (`dask scheduler` and `dask worker` processes on 127.0.0.1):
the same COG, cell for cell, as the core in one process, for any number of workers and any block size,
also when a worker dies in the middle of the run."""
import functools
import http.server
import io
import itertools
import os
import re
import signal
import subprocess
import threading
import time

import numpy as np
import pytest
from osgeo import gdal

from command_line import COMMAND, assert_same_shading, cli
from dask_cluster import Cluster
from relief_shading_plugin.core import Report, ShadeOptions, lattice_blocks, plan_run, shade_dem
from shading import LAMBERT

gdal.UseExceptions()

NETWORK = "models/neural_swisstopo_smr100.onnx"


def core(dem, folder, model=LAMBERT, **options):
    path = str(folder / "core.tif")
    shade_dem(dem, path, model, ShadeOptions(**options))
    return path


@pytest.mark.parametrize("options, block, empty", [
    ({}, 700, 0),
    ({"azimuth": 100.0, "cell_size": 25.0, "blend": 10}, 1024, 0),
    ({"tile_size": 256, "k_min": 0.1, "k_max": 0.5}, 333, 2),   # the two blocks at the bottom right: no data
], ids=["defaults-700", "turned-resampled-1024", "paper-tiles-333"])
def test_a_cluster_gives_the_cores_shading(cluster, terrain, tmp_path, options, block, empty):
    reference = core(terrain, tmp_path, **options)
    flags = [f"--{name.replace('_', '-')}={value}" for name, value in options.items()]
    output = tmp_path / "out" / "shading.tif"
    output.parent.mkdir()
    done = cli("--model-file", LAMBERT, *flags, "--scheduler", cluster.address, "--block-size", block, terrain, output)
    assert done.returncode == 0, done.stderr
    assert "Scanning the elevations on 2 workers" in done.stdout and "one process shades" in done.stdout
    assert (f"({empty} blocks without data left empty)" in done.stdout) == bool(empty)
    assert_same_shading(output, reference)
    assert os.listdir(output.parent) == ["shading.tif"], "the blocks are gone"


def test_local_workers_with_the_shipped_network(terrain, tmp_path):
    """--workers 2 starts a cluster of two processes; the network, on a piece of the terrain."""
    piece = str(tmp_path / "piece.tif")
    gdal.Translate(piece, terrain, srcWin=[1000, 300, 900, 600])
    reference = core(piece, tmp_path, NETWORK)
    output = tmp_path / "shading.tif"
    done = cli("--workers", "2", "--block-size", "512", piece, output)
    assert done.returncode == 0, done.stderr
    assert "Shading 3 blocks of up to 512 x 512 cells on 2 workers (1 block without data left empty)" in done.stdout
    assert_same_shading(output, reference)


def _kill_a_busy_worker(client, run):
    """Wait until each worker shades a block, then SIGKILL one; returns its address."""
    pids, deadline = client.run(os.getpid), time.monotonic() + 120
    while True:
        busy = {worker for worker, keys in client.processing().items() if any("-block-" in str(k) for k in keys)}
        if busy == set(pids):
            break
        assert run.poll() is None and time.monotonic() < deadline, run.communicate()
        time.sleep(0.05)
    victim = next(iter(pids))
    os.kill(pids[victim], signal.SIGKILL)
    return victim


def test_a_worker_killed_in_the_middle_of_the_run(terrain, tmp_path):
    """SIGKILL to one of two workers (no nanny to restart it) while both shade blocks: its task runs again
    on the other, and the COG is complete and the same."""
    reference = core(terrain, tmp_path, NETWORK, tile_size=256)
    cluster, output = Cluster(tmp_path, workers=2, nanny=False), tmp_path / "shading.tif"
    try:
        with cluster.client() as client:
            run = subprocess.Popen([COMMAND, "--tile-size", "256", "--scheduler", cluster.address, "--block-size",
                                    "256", terrain, output], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            victim = _kill_a_busy_worker(client, run)
            _, stderr = run.communicate(timeout=300)
            assert run.returncode == 0, stderr
            assert victim not in client.scheduler_info()["workers"] and len(client.scheduler_info()["workers"]) == 1
    finally:
        cluster.stop()
    assert_same_shading(output, reference)


def test_a_cancelled_cluster_run_leaves_nothing(cluster, terrain, tmp_path):
    output = tmp_path / "out" / "shading.tif"
    output.parent.mkdir()
    run = subprocess.Popen([COMMAND, "--model-file", LAMBERT, "--tile-size", "256", "--scheduler", cluster.address,
                            "--block-size", "200", terrain, output], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True)
    next(line for line in run.stdout if line.startswith("Shading") and "blocks" in line)
    run.send_signal(signal.SIGINT)
    _, stderr = run.communicate(timeout=120)
    assert run.returncode == 130 and stderr.strip() == "neural-hillshade: cancelled: no output was written"
    time.sleep(1)   # tasks that were running when the run was cancelled find their folder gone
    assert os.listdir(output.parent) == []
    with cluster.client() as client:
        assert not any(client.processing().values()), "the run's tasks are cancelled"


# run on each worker: the block at the raster's corner fails its first FAILURES tries, as a flaky disk would
FLAKY_BLOCK = """
import os
from neural_hillshade_cli import cluster
cluster.unpatched_shade_area = getattr(cluster, "unpatched_shade_area", cluster.shade_area)

def flaky(plan, model, area, path, **options):
    if (area.row, area.col) == (0, 0) and len(os.listdir(TRIES)) < FAILURES:
        try_number = len(os.listdir(TRIES)) + 1
        open(os.path.join(TRIES, str(try_number)), "w").close()
        raise OSError(f"the disk went away (try {try_number})")
    return cluster.unpatched_shade_area(plan, model, area, path, **options)

cluster.shade_area = flaky
"""
UNPATCHED = "from neural_hillshade_cli import cluster\ncluster.shade_area = cluster.unpatched_shade_area"


@pytest.mark.parametrize("failures", [2, 3])
def test_a_failing_task_is_retried_twice(cluster, terrain, tmp_path, failures):
    """The README: "A task that fails is retried twice": a block that fails twice is shaded on its third
    try and the run gives the core's shading; one that fails three times fails the run with its error."""
    piece = str(tmp_path / "piece.tif")
    gdal.Translate(piece, terrain, srcWin=[100, 200, 500, 300])
    tries = tmp_path / "tries"
    tries.mkdir()
    output = tmp_path / "out" / "shading.tif"
    output.parent.mkdir()
    with cluster.client() as client:
        client.run(exec, FLAKY_BLOCK, {"TRIES": str(tries), "FAILURES": failures})
        try:
            done = cli("--model-file", LAMBERT, "--scheduler", cluster.address, "--block-size", 256, piece, output)
        finally:
            client.run(exec, UNPATCHED, {})
    assert sorted(os.listdir(tries)) == [str(n + 1) for n in range(failures)]
    if failures == 2:
        assert done.returncode == 0, done.stderr
        assert_same_shading(output, core(piece, tmp_path))
    else:
        assert done.returncode != 0 and "the disk went away (try 3)" in done.stderr, done.stderr
        assert os.listdir(output.parent) == []


def test_the_result_does_not_depend_on_the_block_size(cluster, terrain, tmp_path):
    """Blocks of 150 cells (each tile shaded by many blocks) and one block for the whole raster."""
    piece = str(tmp_path / "piece.tif")
    gdal.Translate(piece, terrain, srcWin=[100, 200, 600, 500])
    shadings = []
    for block in (150, 600):
        output = tmp_path / f"shading{block}.tif"
        done = cli("--model-file", LAMBERT, "--azimuth", "200", "--scheduler", cluster.address, "--block-size", block,
                   piece, output)
        assert done.returncode == 0, done.stderr
        shadings.append(gdal.Open(str(output)).ReadAsArray())
    np.testing.assert_array_equal(*shadings)
    assert_same_shading(tmp_path / "shading150.tif", core(piece, tmp_path, azimuth=200.0))


def test_blocks_along_the_lattice_shade_few_tiles_twice(cluster, terrain, tmp_path):
    """Without --block-size the blocks follow the tile lattice: 2 blocks for 2 workers, which shade one row
    of tiles twice, and the COG is the core's."""
    options = {"tile_size": 256}
    reference = core(terrain, tmp_path, **options)
    output = tmp_path / "out" / "shading.tif"
    output.parent.mkdir()
    done = cli("--model-file", LAMBERT, "--tile-size", "256", "--scheduler", cluster.address, terrain, output)
    assert done.returncode == 0, done.stderr
    shaded, one = map(int, re.search(r"Shaded (\d+) tiles .*one process shades (\d+)", done.stdout).groups())
    assert "Shading 2 blocks along the tile lattice" in done.stdout and one < shaded <= 1.1 * one, done.stdout
    assert_same_shading(output, reference)


def test_an_extent_on_the_cluster(cluster, terrain, tmp_path):
    """The blocks along the lattice of an extent that starts inside the raster, and their COG: the core's."""
    x0, dx, _, y0, _, dy = gdal.Open(terrain).GetGeoTransform()
    extent = (x0 + 50 * dx, y0 + 1050 * dy, x0 + 1950 * dx, y0 + 60 * dy)   # 1900 x 990 cells from (60, 50)
    reference = core(terrain, tmp_path, azimuth=200.0, extent=extent, tile_size=256)   # tiles enough for 2 blocks
    output = tmp_path / "out" / "shading.tif"
    output.parent.mkdir()
    done = cli("--model-file", LAMBERT, "--azimuth", "200", "--tile-size", "256", "--extent", *extent,
               "--scheduler", cluster.address, terrain, output)
    assert done.returncode == 0, done.stderr
    assert "Shading 2 blocks along the tile lattice" in done.stdout
    assert_same_shading(output, reference)


def test_lattice_blocks_cover_the_area_once_with_seams_on_the_cogs_tiles(terrain, tmp_path):
    from neural_hillshade_cli.cog import TILE
    plan = plan_run(terrain, str(tmp_path / "x.tif"), LAMBERT, ShadeOptions(tile_size=256, azimuth=250.0), Report(),
                    str(tmp_path))
    for workers in (1, 2, 3, 8):
        blocks, tiles = lattice_blocks(plan, workers)
        cells = np.zeros((plan.area.height, plan.area.width), int)
        for block in blocks:
            cells[block.row:block.row + block.height, block.col:block.col + block.width] += 1
            assert block.row % TILE == 0 and block.col % TILE == 0
        assert (cells == 1).all() and len(blocks) >= workers
        assert set().union(*tiles) == {t for _, _, needed in plan.windows_of(plan.area) for t in needed}
    assert len(lattice_blocks(plan, 1)[0]) == 1, "one worker shades the area in one block: no tile twice"


@pytest.mark.parametrize("workers", [2, 3, 4])
def test_a_seam_crosses_one_line_of_tiles(terrain, tmp_path, workers):
    """Light from the model's own azimuth: the lattice is the grid, and two blocks side by side share
    only the column (or row) of tiles their seam runs through, never the two tiles of an overlap (wide
    here: a blend of 112 cells in tiles of 512, where the seam in the middle, on the COG's tiles, would
    run through one)."""
    plan = plan_run(terrain, str(tmp_path / "x.tif"), LAMBERT, ShadeOptions(tile_size=512, blend=112), Report(),
                    str(tmp_path))
    blocks, tiles = lattice_blocks(plan, workers)
    assert plan.rotation.identity and len(blocks) >= 2
    for (a, tiles_a), (b, tiles_b) in itertools.combinations(zip(blocks, tiles), 2):
        if a.row == b.row and a.height == b.height and a.col + a.width == b.col:     # side by side
            assert len({tx for _, tx in tiles_a & tiles_b}) == 1, (a, b)
        if a.col == b.col and a.width == b.width and a.row + a.height == b.row:     # one above the other
            assert len({ty for ty, _ in tiles_a & tiles_b}) == 1, (a, b)


class _RangeHandler(http.server.SimpleHTTPRequestHandler):
    """Files with HTTP range requests, as GDAL's /vsicurl/ reads them (a window's bytes, not the file)."""

    def send_head(self):
        path = self.translate_path(self.path)
        if not os.path.isfile(path) or "Range" not in self.headers:
            return super().send_head()
        size = os.path.getsize(path)
        first, _, last = self.headers["Range"].removeprefix("bytes=").partition("-")
        first, last = int(first), min(int(last or size - 1), size - 1)
        with open(path, "rb") as file:
            file.seek(first)
            body = file.read(last - first + 1)
        self.send_response(206)
        self.send_header("Content-Range", f"bytes {first}-{last}/{size}")
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Accept-Ranges", "bytes")
        self.end_headers()
        return io.BytesIO(body)

    def log_message(self, *args):
        pass


def test_a_dem_read_over_http(cluster, terrain, tmp_path):
    """The workers read the DEM from a web server through GDAL's /vsicurl/ (range requests, as web servers
    and object stores answer them)."""
    served = tmp_path / "served"
    served.mkdir()
    gdal.Translate(str(served / "dem.tif"), terrain, srcWin=[0, 0, 1200, 700], creationOptions=["TILED=YES"])
    handler = functools.partial(_RangeHandler, directory=str(served))
    with http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler) as server:
        threading.Thread(target=server.serve_forever, daemon=True).start()
        url = f"/vsicurl/http://127.0.0.1:{server.server_address[1]}/dem.tif"
        done = cli("--model-file", LAMBERT, "--scheduler", cluster.address, "--block-size", 400, url,
                   tmp_path / "shading.tif")
        server.shutdown()
    assert done.returncode == 0, done.stderr
    assert_same_shading(tmp_path / "shading.tif", core(str(served / "dem.tif"), tmp_path))
