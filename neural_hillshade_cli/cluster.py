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
import os
import resource
import time
import uuid

from dask.distributed import Client, LocalCluster, as_completed, get_worker
from osgeo import gdal

from relief_shading_plugin.core.model import load_model
from relief_shading_plugin.core.raster_io import gdal_exceptions, open_elevation
from relief_shading_plugin.core.shade import scan_area, shade_area
from relief_shading_plugin.core.windows import windows

BLOCK = 8192         # output cells per side of a block: tiles at block edges are shaded twice, so larger is faster
RETRIES = 2          # a task that fails (e.g. a network read) runs again, on any worker
GDAL_CACHE = 256 * 2 ** 20   # bytes of GDAL's block cache in a worker, whatever the computer's memory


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
def _model(path):
    # one onnxruntime thread per task: a worker runs a task on each of its threads, so it uses the cores
    # its threads stand for, not every core of the computer
    return load_model(path, threads=1)


def _peak_rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _scan_task(source, band, area):
    with gdal_exceptions():
        return scan_area(open_elevation(source, band), band, area)


def _shade_task(plan, area, path):
    gdal.SetCacheMax(GDAL_CACHE)
    started = time.perf_counter()
    path, tiles = shade_area(plan, _model(plan.model_path), area, path)
    return {"path": path, "tiles": tiles, "seconds": time.perf_counter() - started,
            "worker": get_worker().address, "peak_rss_mb": _peak_rss_mb()}


class ClusterRun(contextlib.ExitStack):
    """Runs a plan's tasks in blocks of `block_size` cells a side on the cluster that connect(workers,
    scheduler) reaches, telling `report`. It connects at its first task, so that the checks of planning
    come first, and lets go of the cluster at the end of its `with` block."""

    def __init__(self, block_size, report, workers=None, scheduler=None):
        super().__init__()
        self.block_size, self.report, self.where = block_size, report, (workers, scheduler)
        self.run = uuid.uuid4().hex[:8]   # task names of this run, apart from other runs on the scheduler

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
        self.report.info(f"Scanning the elevations on {self.workers()} workers.")
        areas = [(source, band, area) for area in windows(height, width, self.block_size)]
        parts = [result for _, result in self._gather("scan", _scan_task, areas, lambda args: args[2].size)]
        return min(p[0] for p in parts), max(p[1] for p in parts), sum(p[2] for p in parts)

    def shade(self, plan, folder):
        """Shade every block of the plan into GeoTIFFs in `folder`; returns [(area, file)] in grid order."""
        areas = windows(plan.grid.height, plan.grid.width, self.block_size)
        self.report.info(f"Shading {len(areas)} blocks of up to {self.block_size} x {self.block_size} cells on "
                         f"{self.workers()} workers.")
        tasks = [(plan, area, os.path.join(folder, f"block_{area.row}_{area.col}.tif")) for area in areas]
        started, tiles, peak = time.perf_counter(), 0, {}
        for (_, area, _), result in self._gather("block", _shade_task, tasks, lambda args: args[1].size):
            if not peak:
                self.report.info(f"The first block took {result['seconds']:.1f} s on a worker.")
            tiles += result["tiles"]
            peak[result["worker"]] = max(peak.get(result["worker"], 0), result["peak_rss_mb"])
        self.report.info(f"Shaded {tiles} tiles in {len(areas)} blocks in {time.perf_counter() - started:.1f} s "
                         f"({tiles - plan.tile_count} more than one process, at block edges); peak memory of "
                         f"a worker {max(peak.values()):.0f} MB.")
        return [(area, path) for _, area, path in tasks]
