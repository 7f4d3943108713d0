"""Tile shading and the one block loop, in the manner of GDAL's GDALGeneric3x3Processing.

TileShader runs the model: the network on the DEM turned onto the lattice, tile by tile, weighted
by the blending ramps. The loop leaves the model to it: per window of the output grid (in the order
of a plan's windows) it has the tiles the window needs shaded, blends them, turns the result back
onto the grid, applies the tone and water, writes the window and forgets the tiles no later window
needs. A tile whose output no cell with data reads (open sea on a DEM whose sea is nodata) is left
unshaded, zeros: its cells are nodata wherever written, so no pixel changes.
"""
import collections
import math
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .errors import Cancelled
from .normalise import normalise_elevation
from .raster_io import ShadingWriter
from .sampling import sample, sample_axes
from .tiling import output_cells


AHEAD = 2   # tiles shaded ahead a thread, beyond those in the network, while a window is finished


class TileShader:
    """Shades lattice tiles (weighted by their blending ramps) and keeps them while windows need them."""

    def __init__(self, model, elevations, rotation, tiles, z_range, k_range):
        self.model, self.elevations, self.rotation, self.tiles = model, elevations, rotation, tiles
        self.z_range, self.k_range = z_range, k_range
        self.weights = tiles.ramp()[:, None] * tiles.across.ramp()[None, :]
        self.cache = {}

    def network_input(self, tile):
        """The normalised elevations that tile (ty, tx) sees, from the DEM turned onto the lattice."""
        (rows, cols), (ty, tx) = (self.tiles, self.tiles.across), tile
        u = ty * rows.step + np.arange(rows.input_size) - rows.border
        v = tx * cols.step + np.arange(cols.input_size) - cols.border
        size = self.elevations.height, self.elevations.width
        if self.rotation.identity:   # the lattice is the grid, shifted
            rows, cols = u - self.rotation.offset[0], v - self.rotation.offset[1]
            z = sample_axes(self.elevations.read, rows, cols, *size, limits=self.z_range)
        else:
            z = sample(self.elevations.read, *self.rotation.to_grid(*np.meshgrid(u, v, indexing="ij")), *size,
                       limits=self.z_range)
        return normalise_elevation(z, *self.z_range, *self.k_range)[None, None]

    def shaded(self, schedule, area):
        """The shaded tiles of `schedule` (a list), in its order: the model's tiles_at_once in the network side
        by side (a single tile, as a small view's, on all threads), the next tiles' inputs prepared
        meanwhile, and as many shaded ahead while the caller finishes and writes a window (a tile's
        shading is a few MB). A tile whose output no cell of `area` (a Window of the grid) with data
        reads comes out as zeros, neither read nor shaded."""
        at_once = min(self.model.tiles_at_once, len(schedule)) or 1
        network, ahead = threading.Semaphore(at_once), AHEAD * at_once + 1

        def shade(tile):
            cells = output_cells(self.rotation, self.tiles, tile, area)
            if cells is None or not self.elevations.any_data(cells.row, cells.col, cells.height, cells.width):
                return np.zeros(self.weights.shape, np.float32)
            network_input = self.network_input(tile)
            with network:
                return self.model.run(network_input, side_by_side=at_once > 1)[0, 0] * self.weights

        pool, pending = ThreadPoolExecutor(max_workers=at_once + 1), collections.deque()
        try:
            for tile in schedule:
                pending.append(pool.submit(shade, tile))
                if len(pending) > ahead:
                    yield pending.popleft().result()
            while pending:
                yield pending.popleft().result()
        finally:   # cancelled or failed: the tiles not started are dropped
            pool.shutdown(wait=True, cancel_futures=True)

    def on_grid(self, needed, polygon, window):
        """The blended shading turned back onto the cells of a window."""
        u0, v0, values = self.blended(needed, polygon)
        if self.rotation.identity:
            top, left = window.row + self.rotation.offset[0] - u0, window.col + self.rotation.offset[1] - v0
            return values[top:top + window.height, left:left + window.width]
        rows = np.arange(window.row, window.row + window.height)
        cols = np.arange(window.col, window.col + window.width)
        u, v = self.rotation.to_lattice(*np.meshgrid(rows, cols, indexing="ij"))
        return sample(lambda r, c, h, w: values[r:r + h, c:c + w], u - u0, v - v0, *values.shape)

    def blended(self, needed, polygon):
        """Blended shading on the lattice cells around a window; returns (origin u, origin v, values)."""
        rows, cols = self.tiles, self.tiles.across
        u0, v0 = (math.floor(polygon[:, i].min()) for i in (0, 1))
        u1, v1 = (math.floor(polygon[:, i].max()) + 2 for i in (0, 1))
        values = np.zeros((u1 - u0, v1 - v0), np.float32)
        for ty, tx in needed:
            a, c = ty * rows.step, tx * cols.step
            top, left = max(a, u0), max(c, v0)
            bottom, right = min(a + rows.output_size, u1), min(c + cols.output_size, v1)
            if top < bottom and left < right:
                values[top - u0:bottom - u0, left - v0:right - v0] += \
                    self.cache[ty, tx][top - a:bottom - a, left - c:right - c]
        return u0, v0, values


def _finished(plan, elevations, window, shading):
    """A window's shading with water and the tone controls applied, and which of its cells hold data
    (water does, unless it is to be nodata)."""
    block = (window.row, window.col, window.height, window.width)
    valid = elevations.valid(*block)
    if plan.tone is None:
        return shading, valid
    if valid.any():   # a window of nodata (and water) reads no elevation: the holes there need no filling
        rows = np.arange(window.row - 1, window.row + window.height + 1)
        cols = np.arange(window.col - 1, window.col + window.width + 1)
        shading = plan.tone.apply(shading, sample_axes(elevations.read, rows, cols, elevations.height,
                                                       elevations.width))
    if plan.water is not None:
        ids = plan.water.ids(*block)
        water = ids > 0
        shading[water] = plan.tone.water_tone(plan.water.levels[ids[water]])
        valid = valid & ~water if plan.water.nodata else valid | water
    return shading, valid


def _shade_windows(windows, shader, plan, elevations, writer, area, report):
    """The block loop: shade the tiles each window needs, write the window, forget spent tiles.
    Windows are cells of the grid, those of `area`, where the writer's raster starts."""
    last_use = {tile: i for i, (_, _, needed) in enumerate(windows) for tile in needed}
    tiles = shader.shaded(list(last_use), area)   # dicts keep the order of first need
    shaded, started = 0, time.perf_counter()
    try:
        for index, (window, polygon, needed) in enumerate(windows):
            for tile in needed:
                if tile not in shader.cache:
                    if report.cancelled():
                        raise Cancelled()
                    shader.cache[tile] = next(tiles)
                    if report.cancelled():   # also after the tile: a view of one tile stops before it is written
                        raise Cancelled()
                    shaded += 1
                    report.progress(shaded / len(last_use))
                    if shaded == 1 and len(last_use) > 1:
                        seconds = time.perf_counter() - started
                        report.info(f"The first tile took {seconds:.2f} s: about {seconds * len(last_use):.0f} s "
                                    f"for all {len(last_use)} tiles on this computer.")
            shading, valid = _finished(plan, elevations, window, shader.on_grid(needed, polygon, window))
            writer.write(window.shifted(-area.row, -area.col), shading, valid)
            for tile in needed:
                if last_use[tile] == index:
                    del shader.cache[tile]
    finally:
        tiles.close()
    return len(last_use)


def write_shading(plan, model, elevations, windows, path, area, report, colouring=None):
    """Shade `windows` of `area` (a Window of the grid) into an 8-bit GeoTIFF of the area at `path`,
    which appears only when complete; with `colouring` (colour.Colouring), the colour relief in RGBA.
    Returns (the file written, the tiles shaded)."""
    grid = plan.area_grid(area)
    writer = ShadingWriter(path, grid, plan.projection, plan.metadata) if colouring is None else \
        colouring.writer(path, grid, plan.projection, plan.metadata, elevations, plan.water, (area.row, area.col))
    try:
        shader = TileShader(model, elevations, plan.rotation, plan.tiles, plan.z_range, plan.k_range)
        tile_count = _shade_windows(windows, shader, plan, elevations, writer, area, report)
        writer.commit()
    except BaseException:
        writer.discard()
        raise
    return writer.path, tile_count
