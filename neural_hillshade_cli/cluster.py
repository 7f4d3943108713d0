"""Shading on a Dask cluster: the only module of Neural Hillshade that imports dask.

The plan is made once, by this process; its one scan of the elevations runs as tasks over blocks
of the raster. The area is then cut into blocks along the plan's tile lattice (core.lattice_blocks:
few tiles shaded by two blocks), and each task shades one block with the core (shade_area): it opens
the DEM itself, reads only the cells its tiles need and writes the block as a GeoTIFF into the run's
folder beside OUTPUT, which every worker must reach (one file system, shared); for the colour relief
it colours the block as it shades it, with the plan's one Colouring, in RGBA. The COG's overviews
are tasks too, a square each, run as soon as the blocks they read are shaded (cog.make_square). A
worker lost in the middle of a task costs only that task: the scheduler gives it to another worker,
which writes the same block.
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

from relief_shading_plugin.core import (SHELL, Window, cut, gdal_exceptions, lattice_blocks, load_model, naming,
                                        scan_block, shade_area)

from .cog import RGBA, make_square, overview_count, squares

# By default the blocks follow the tile lattice (core.lattice_blocks): as few tiles shaded twice as keep
# every worker busy. --block-size cuts square blocks instead, and the scan in blocks of that size too.
SCAN_BLOCK = 4096    # cells a side of the scan's blocks: where a block of the shading finds no data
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


def _shade_task(plan, area, path, device, colouring=None):
    gdal.SetCacheMax(GDAL_CACHE)
    started = time.perf_counter()
    with naming(SHELL):
        path, tiles = shade_area(plan, _model(plan.model_path, device), area, path, colouring=colouring)
    return {"path": path, "tiles": tiles, "seconds": time.perf_counter() - started,
            "worker": get_worker().address, "peak_rss_mb": _peak_rss_mb()}


def _square_task(square, parts, whole, overviews, folder, *blocks, bands=1):
    """A square's overviews, once the blocks it reads (`blocks`, their results) are shaded."""
    gdal.SetCacheMax(GDAL_CACHE)
    with gdal_exceptions():
        made = make_square(square, parts, whole, overviews, folder, bands)
    return dict(made, worker=get_worker().address, peak_rss_mb=_peak_rss_mb())


class ClusterRun(contextlib.ExitStack):
    """Runs a plan's tasks in blocks of `block_size` cells a side (None: along the tile lattice) on the cluster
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

    def _submit(self, name, function, index, args, dependencies=(), priority=0, **keywords):
        return self.client.submit(function, *args, *dependencies, key=f"neural-hillshade-{name}-{self.run}-{index}",
                                  retries=RETRIES, priority=priority, **keywords)

    def _gather(self, futures, cells):
        """Yield (arguments, result) of each future of {future: arguments} as it finishes, with progress by
        cells(arguments). Every task is cancelled if one fails or the run is interrupted."""
        total, done = sum(map(cells, futures.values())) or 1, 0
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
        self.scan_block = self.block_size or SCAN_BLOCK
        self.report.info(f"Scanning the elevations on {_count(workers, 'worker')}.")
        started = time.perf_counter()
        areas = sorted(((source, band, area) for area in cut(Window(0, 0, height, width), self.scan_block)),
                       key=lambda args: args[2].size, reverse=True)
        futures = {self._submit("scan", _scan_task, index, args, priority=-index): args
                   for index, args in enumerate(areas)}
        parts = {args[2]: result for args, result in self._gather(futures, lambda args: args[2].size)}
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

    def _blocks(self, plan, workers):
        """The blocks of the plan's area, and the words that describe them."""
        if self.block_size:
            return cut(plan.area, self.block_size), f"of up to {self.block_size} x {self.block_size} cells"
        blocks, tiles = lattice_blocks(plan, workers)
        shaded = sum(map(len, tiles))
        return blocks, (f"along the tile lattice, up to {max(b.height for b in blocks)} x "
                        f"{max(b.width for b in blocks)} cells ({shaded} tiles where one process shades "
                        f"{plan.tile_count}: x{shaded / max(plan.tile_count, 1):.3f})")

    def shade_blocks(self, plan, folder, colouring=None):
        """Shade the plan's area in blocks into GeoTIFFs in `folder` (with `colouring`, a core.Colouring over
        the plan's elevations: the colour relief in RGBA), and the overviews of the COG in squares as soon
        as the blocks they read are shaded. Returns ([(block, file)] in grid order, [(square, its overviews:
        cog.make_square)]). A block without data is left out: its cells are nodata however they shade."""
        workers, area = self.workers(), plan.area
        blocks, described = self._blocks(plan, workers)
        # an extent wholly without data still makes one block: the mosaic takes its band from the blocks
        areas = [block for block in blocks if not self._without_data(block)] or blocks[:1]
        empty = len(blocks) - len(areas)
        self.report.info(f"Shading {_count(len(areas), 'block')} {described} on {_count(workers, 'worker')}"
                         + (f" ({_count(empty, 'block')} without data left empty)." if empty else "."))
        shaded = [(block, os.path.join(folder, f"block_{block.row}_{block.col}.tif")) for block in areas]
        order = sorted(range(len(shaded)), key=lambda index: shaded[index][0].size, reverse=True)
        futures = {self._submit("block", _shade_task, rank, (plan, *shaded[index], self.device, colouring),
                                priority=-rank): ("block", shaded[index][0]) for rank, index in enumerate(order)}
        block_futures = {block: future for future, (_, block) in futures.items()}
        parts = [(block.shifted(-area.row, -area.col), path) for block, path in shaded]
        overviews, bands = overview_count(area.height, area.width), 1 if colouring is None else RGBA
        for index, (square, meeting, whole) in enumerate(squares(area.height, area.width, parts)):
            needed = [block_futures[part.shifted(area.row, area.col)] for part, _ in meeting]
            # after every block: a square waits for its blocks, and the blocks go first where workers are free
            futures[self._submit("overviews", _square_task, index, (square, meeting, whole, overviews, folder),
                                 needed, priority=-len(order) - index, bands=bands)] = ("square", square)
        started, tiles, peak, made, last_block = time.perf_counter(), 0, {}, [], None
        cells = {"block": lambda block: block.size, "square": lambda square: 0}
        for (kind, window), result in self._gather(futures, lambda args: cells[args[0]](args[1])):
            peak[result["worker"]] = max(peak.get(result["worker"], 0), result["peak_rss_mb"])
            if kind == "square":
                made.append((window, result))
                continue
            if last_block is None:
                self.report.info(f"The first block took {result['seconds']:.1f} s on a worker.")
            tiles += result["tiles"]
            last_block = time.perf_counter() - started
        self.report.info(f"Shaded {tiles} tiles ({tiles * plan.tiles.cells:,} cells computed) in "
                         f"{_count(len(areas), 'block')} in {last_block:.1f} s (one process shades "
                         f"{plan.tile_count}: x{tiles / max(plan.tile_count, 1):.3f}), the overviews in "
                         f"{_count(len(made), 'square')} by {time.perf_counter() - started:.1f} s; peak memory of a "
                         f"worker {max(peak.values()):.0f} MB.")
        return shaded, made
