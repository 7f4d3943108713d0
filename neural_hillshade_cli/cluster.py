"""Shading on a Dask cluster: the only module of Neural Hillshade that imports dask.

The plan is made once, by this process; its one scan of the elevations runs as tasks over blocks
of the raster. The output grid is then split into blocks of windows on the plan's global tile
lattice, and each task shades one block with the core (shade_area): it opens the DEM itself,
reads only the cells its tiles need and writes the block as a GeoTIFF into the run's folder beside
OUTPUT, which every worker must reach (one file system, shared). A worker lost in the middle of a
task costs only that task: the scheduler gives it to another worker, which writes the same block.
"""
import contextlib
import functools
import logging
import math
import os
import resource
import time
import uuid

from dask.distributed import Client, LocalCluster, as_completed, get_worker
from osgeo import gdal

from relief_shading_plugin.core import SHELL, WINDOW, Window, cut, load_model, naming, scan_block, shade_area

# Output cells per side of a block, by default. A tile at a block's edge is shaded by both blocks: on a
# large raster the network does x1.28 the work of one process at 8192-cell blocks, x1.12 at 16384 (with
# 1280-cell tiles). So blocks are large, at least SMALLEST_BLOCK, and up to LARGEST_BLOCK as long as each
# worker gets BLOCKS_PER_WORKER blocks (all stay busy to the end); in whole windows of the core.
SMALLEST_BLOCK, LARGEST_BLOCK = 8192, 16384
BLOCKS_PER_WORKER = 3
RETRIES = 2          # a task that fails (e.g. a network read) runs again, on any worker
GDAL_CACHE = 128 * 2 ** 20   # bytes of GDAL's block cache in a worker, whatever the computer's memory


@contextlib.contextmanager
def connect(workers=None, scheduler=None):
    """A client of the Dask scheduler at `scheduler`, or of a cluster of `workers` processes on this
    computer, with one thread each (stopped afterwards)."""
    if scheduler:
        with Client(scheduler, timeout="30s") as client:
            yield client
        return
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield client


@functools.lru_cache(maxsize=2)
def _model(path, device):
    # one onnxruntime thread per task: a worker runs a task on each of its threads, so it uses the cores
    # its threads stand for, not every core of the computer
    return load_model(path, threads=1, device=device)


def _count(number, thing):
    return f"{number} {thing}{'s' * (number != 1)}"


def _peak_rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _scan_task(source, band, area):
    with naming(SHELL):   # the command line's tasks: their messages name its options
        return scan_block(source, band, area)


def _shade_task(plan, area, path, device):
    gdal.SetCacheMax(GDAL_CACHE)
    started = time.perf_counter()
    with naming(SHELL):
        path, tiles = shade_area(plan, _model(plan.model_path, device), area, path)
    return {"path": path, "tiles": tiles, "seconds": time.perf_counter() - started,
            "worker": get_worker().address, "peak_rss_mb": _peak_rss_mb()}


def default_block(height, width, workers):
    """The default side of the blocks of a raster of height x width cells on `workers` workers."""
    even = math.sqrt(height * width / (BLOCKS_PER_WORKER * workers)) // WINDOW * WINDOW
    return int(min(LARGEST_BLOCK, max(SMALLEST_BLOCK, even)))


class ClusterRun(contextlib.ExitStack):
    """Runs a plan's tasks in blocks of `block_size` cells a side (None: default_block) on the cluster
    that connect(workers, scheduler) reaches, the network on each worker's `device` (core.model.DEVICES),
    telling `report`. It connects at its first task, so that the checks of planning come first, and lets
    go of the cluster at the end of its `with` block."""

    def __init__(self, block_size, report, device="auto", workers=None, scheduler=None):
        super().__init__()
        self.block_size, self.report, self.device, self.where = block_size, report, device, (workers, scheduler)
        self.run = uuid.uuid4().hex[:8]   # task names of this run, apart from other runs on the scheduler
        self.scan_block, self.empty = None, set()   # the scan's blocks, and the corners of those without data

    @functools.cached_property
    def client(self):
        return self.enter_context(connect(*self.where))

    def _gather(self, name, function, arguments, cells):
        """Submit function(*argument) for each, largest first; yield (argument, result) as they finish,
        with progress by cells. Every task is cancelled if one fails or the run is interrupted."""
        futures = {self.client.submit(function, *args, key=f"neural-hillshade-{name}-{self.run}-{index}",
                                      retries=RETRIES, priority=-index): args
                   for index, args in enumerate(sorted(arguments, key=cells, reverse=True))}
        total, done = sum(map(cells, arguments)), 0
        try:
            for future in as_completed(futures):
                args = futures[future]
                result = future.result()
                done += cells(args)
                self.report.progress(done / total)
                yield args, result
        except BaseException:
            self.client.cancel(list(futures))
            raise

    def workers(self):
        """The workers' count, once at least one has joined the scheduler."""
        if not self.client.scheduler_info()["workers"]:
            self.report.info("Waiting for a worker to join the scheduler.")
            self.client.wait_for_workers(1)
        return len(self.client.scheduler_info()["workers"])

    def scan(self, source, band, height, width):
        """The plan's scan of the raster at `source`, block by block on the workers."""
        workers = self.workers()
        self.scan_block = self.block_size or default_block(height, width, workers)
        self.report.info(f"Scanning the elevations on {_count(workers, 'worker')}.")
        started = time.perf_counter()
        areas = [(source, band, area) for area in cut(Window(0, 0, height, width), self.scan_block)]
        parts = {args[2]: result for args, result in self._gather("scan", _scan_task, areas, lambda a: a[2].size)}
        self.empty = {(area.row, area.col) for area, (_, _, missing) in parts.items() if missing == area.size}
        self.report.info(f"Scanned {height * width:,} cells in {time.perf_counter() - started:.1f} s.")
        return (min(p[0] for p in parts.values()), max(p[1] for p in parts.values()),
                sum(p[2] for p in parts.values()))

    def _without_data(self, block):
        """Whether the scan found no data in any of its blocks that `block` (a Window of the grid) meets."""
        step = self.scan_block
        return all((row, col) in self.empty
                   for row in range(block.row // step * step, block.row + block.height, step)
                   for col in range(block.col // step * step, block.col + block.width, step))

    def shade(self, plan, folder):
        """Shade the plan's area, in blocks from its corner, into GeoTIFFs in `folder`; returns [(block,
        file)] in grid order. A block without data is left out: its cells are nodata however they shade."""
        workers, area = self.workers(), plan.area
        size = self.block_size or default_block(area.height, area.width, workers)
        blocks = cut(area, size)
        # an extent wholly without data still makes one block: the mosaic takes its band from the blocks
        areas = [block for block in blocks if not self._without_data(block)] or blocks[:1]
        empty = len(blocks) - len(areas)
        self.report.info(f"Shading {_count(len(areas), 'block')} of up to {size} x {size} "
                         f"cells on {_count(workers, 'worker')}"
                         + (f" ({_count(empty, 'block')} without data left empty)." if empty else "."))
        tasks = [(plan, area, os.path.join(folder, f"block_{area.row}_{area.col}.tif"), self.device) for area in areas]
        started, tiles, peak = time.perf_counter(), 0, {}
        for _, result in self._gather("block", _shade_task, tasks, lambda args: args[1].size):
            if not peak:
                self.report.info(f"The first block took {result['seconds']:.1f} s on a worker.")
            tiles += result["tiles"]
            peak[result["worker"]] = max(peak.get(result["worker"], 0), result["peak_rss_mb"])
        self.report.info(f"Shaded {tiles} tiles ({tiles * plan.tiles.input_size ** 2:,} cells computed) in "
                         f"{_count(len(areas), 'block')} in {time.perf_counter() - started:.1f} s (one process shades "
                         f"{plan.tile_count}: each block shades the tiles at its edges too); peak memory of a worker "
                         f"{max(peak.values()):.0f} MB.")
        return [(area, path) for _, area, path, _ in tasks]
