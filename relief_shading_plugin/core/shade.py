"""Shade a DEM file with a relief-shading model, window by window.

The block loop lives here; what each tile computes is the model's business. A run is planned once
for the whole raster (plan_shading: the model, the grid, the elevation and K ranges, the light's
rotation and the tile lattice), then its windows are shaded: per window of the output grid, find the
lattice tiles it needs (see tiling and rotation), shade those not cached, blend them, turn the
result back onto the grid and write it. Because the lattice is global, any area of the grid can be
shaded apart from the rest (shade_area) and its cells come out as the whole run makes them:
shade_dem shades every window in one process, other adapters split the windows over many.
"""
import dataclasses
import math
import os
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Optional

import numpy as np
from osgeo import gdal

from .errors import Cancelled, ShadingError
from .grid import Grid, ground_cells, metres_per_cell, native_grid, shading_grid
from .model import load_model, model_file
from .normalise import EXAGGERATION_POWER, automatic_k_range, check_k_range, check_z_range, normalise_elevation
from .raster_io import (FILL_DISTANCE, Elevations, ShadingWriter, gdal_exceptions, open_elevation, refuse_overwriting,
                        resampled)
from .rotation import Rotation, sample, sample_axes
from .scale import cell_size_from_scale
from .tiling import SIZE_MULTIPLE, TileGeometry, reflect
from .tone import NEUTRAL, Tone, check_controls
from .water import Water, water_bodies
from .windows import Window, windows

SAMPLING_MARGIN = 2        # lattice cells around a window for bilinear sampling
# input cells of a tile tried when the model accepts any size; above 1280 the network's
# activations pass 1 GB
LARGE_TILES = range(768, 1280 + 1, SIZE_MULTIPLE)
WINDOW = 1024              # output cells per side of a window
CELL_SIZE_WARNING_RATIO = 10
MAX_REFINEMENT = 4          # CELL_SIZE may be at most this many times finer than the DEM's cells
SMALLEST_MEANINGFUL = 32    # cells a side below which the network sees too little terrain


class Report:
    """What the core tells its caller; the QGIS algorithm maps it onto its feedback."""

    def info(self, message):
        pass

    def warning(self, message):
        pass

    def progress(self, fraction):
        pass

    def cancelled(self):
        return False


@dataclass
class ShadeOptions:
    band: int = 1
    azimuth: Optional[float] = None      # default: the model's training azimuth
    k_min: Optional[float] = None        # default: the model's
    k_max: Optional[float] = None
    z_min: Optional[float] = None        # default: the raster's own range
    z_max: Optional[float] = None
    cell_size: Optional[float] = None    # metres; default: the raster's own
    blend: int = 20
    tile_size: Optional[int] = None      # input cells; default: the fastest of LARGE_TILES where the model allows
    precision: str = "auto"              # "auto": the int8 model where the CPU runs it faster
    window: int = WINDOW
    # the cartographer's controls (see tone and water); None leaves the network's shading as it is
    aerial_perspective: Optional[float] = None   # -1 to 1: contrast rising (> 0) or falling with elevation
    contrast: Optional[float] = None     # factor around the tone of flat land; 1 unchanged
    brightness: Optional[float] = None   # -1 to 1: a curve that keeps black and white
    flat_detail: Optional[float] = None  # 0 to 1: analytic detail blended into gentle slopes
    water: Optional[str] = None          # polygons of lakes and sea: any vector OGR reads, any CRS
    water_layer: Optional[str] = None    # its layer (default: the first)
    water_nodata: bool = False           # water comes out as nodata instead of one even tone
    extent: Optional[tuple] = None       # (x_min, y_min, x_max, y_max) in the DEM's CRS: shade only that
    map_scale: Optional[float] = None    # denominator: sets the cell size where cell_size is None
    device: str = "auto"                 # "auto", "cpu" or "gpu": where onnxruntime runs the network


@dataclass
class ShadeResult:
    path: str
    model: str
    azimuth: float
    k_range: tuple
    z_range: tuple
    cell_size_m: float
    seconds: float


def computed_cells(tiles, polygon):
    """Cells the network computes to cover a lattice polygon: its tiles, input-sized."""
    return len(tiles_for_window(tiles, polygon)) * tiles.input_size ** 2


def choose_tiles(info, options, rotation, height, width):
    """Tile geometry: the model's own or the user's; where the model accepts any size, by default
    the large tile that computes the fewest cells for the whole raster (so never per window)."""
    native = TileGeometry(info.tiles.input_size, info.tiles.output_size, options.blend)
    if options.tile_size not in (None, native.input_size) and not info.dynamic_size:
        raise ShadingError(f"The model only accepts {native.input_size}-cell tiles, not {options.tile_size}.")
    if not info.dynamic_size:
        return native
    if options.tile_size and (options.tile_size % SIZE_MULTIPLE or options.tile_size < native.input_size):
        raise ShadingError(f"The tile size {options.tile_size} must be a multiple of {SIZE_MULTIPLE} and at least "
                           f"the model's {native.input_size}.")
    # no larger than the whole lattice needs, so a small raster is one tile
    enough = rotation.extent + 2 * (native.border + native.blend + SAMPLING_MARGIN)
    enough = -(-enough // SIZE_MULTIPLE) * SIZE_MULTIPLE
    candidates = [options.tile_size] if options.tile_size else LARGE_TILES
    sizes = sorted({max(native.input_size, min(size, enough)) for size in candidates})
    raster = lattice_polygon(rotation, Window(0, 0, height, width))
    return min((native.resized(size) for size in sizes), key=lambda tiles: computed_cells(tiles, raster))


def lattice_polygon(rotation, window, margin=SAMPLING_MARGIN):
    """Corners, on the lattice, of a window grown by `margin` cells (room for bilinear sampling)."""
    rows = [window.row - margin, window.row - margin, window.row + window.height - 1 + margin,
            window.row + window.height - 1 + margin]
    cols = [window.col - margin, window.col + window.width - 1 + margin,
            window.col + window.width - 1 + margin, window.col - margin]
    u, v = rotation.to_lattice(np.array(rows, float), np.array(cols, float))
    return np.stack([u, v], axis=1)


def _clip(polygon, axis, limit, keep_above):
    """Sutherland-Hodgman: the part of a convex polygon on one side of a line axis = limit."""
    inside = (polygon[:, axis] >= limit) if keep_above else (polygon[:, axis] <= limit)
    kept = []
    for i in range(len(polygon)):
        a, b = polygon[i], polygon[(i + 1) % len(polygon)]
        if inside[i]:
            kept.append(a)
        if inside[i] != inside[(i + 1) % len(polygon)]:
            t = (limit - a[axis]) / (b[axis] - a[axis])
            kept.append(a + t * (b - a))
    return np.array(kept).reshape(-1, 2)


def tiles_for_window(tiles, polygon):
    """Lattice tiles (ty, tx) whose output cells meet the polygon."""
    needed = []
    u_lo, u_hi = math.floor(polygon[:, 0].min()), math.floor(polygon[:, 0].max()) + 1
    for ty in tiles.tiles_covering(u_lo, u_hi + 1):
        band = _clip(_clip(polygon, 0, ty * tiles.step, True), 0, ty * tiles.step + tiles.output_size - 1, False)
        if len(band):
            v_lo, v_hi = math.floor(band[:, 1].min()), math.floor(band[:, 1].max()) + 1
            needed.extend((ty, tx) for tx in tiles.tiles_covering(v_lo, v_hi + 1))
    return needed


class TileShader:
    """Shades lattice tiles (weighted by their blending ramps) and keeps them while windows need them."""

    def __init__(self, model, elevations, rotation, tiles, z_range, k_range):
        self.model, self.elevations, self.rotation, self.tiles = model, elevations, rotation, tiles
        self.z_range, self.k_range = z_range, k_range
        ramp = tiles.ramp()
        self.weights = ramp[:, None] * ramp[None, :]
        self.cache = {}

    def network_input(self, tile):
        """The normalised elevations that tile (ty, tx) sees, from the DEM turned onto the lattice."""
        t, (ty, tx) = self.tiles, tile
        offsets = np.arange(t.input_size) - t.border
        u, v = ty * t.step + offsets, tx * t.step + offsets
        size = self.elevations.height, self.elevations.width
        if self.rotation.identity:   # the lattice is the grid, shifted
            rows, cols = u - self.rotation.offset[0], v - self.rotation.offset[1]
            z = sample_axes(self.elevations.read, rows, cols, *size, limits=self.z_range)
        else:
            z = sample(self.elevations.read, *self.rotation.to_grid(*np.meshgrid(u, v, indexing="ij")), *size,
                       limits=self.z_range)
        return normalise_elevation(z, *self.z_range, *self.k_range)[None, None]

    def shade(self, network_input):
        return self.model.run(network_input)[0, 0] * self.weights

    def inputs(self, schedule):
        """Network inputs in the order of `schedule`, each prepared while the model shades the one before."""
        with ThreadPoolExecutor(max_workers=1) as reader:
            pending = None
            for tile in schedule:
                ahead = reader.submit(self.network_input, tile)
                if pending is not None:
                    yield pending.result()
                pending = ahead
            if pending is not None:
                yield pending.result()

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
        t = self.tiles
        u0, v0 = (math.floor(polygon[:, i].min()) for i in (0, 1))
        u1, v1 = (math.floor(polygon[:, i].max()) + 2 for i in (0, 1))
        values = np.zeros((u1 - u0, v1 - v0), np.float32)
        for ty, tx in needed:
            a, c = ty * t.step, tx * t.step
            top, left = max(a, u0), max(c, v0)
            bottom, right = min(a + t.output_size, u1), min(c + t.output_size, v1)
            if top < bottom and left < right:
                values[top - u0:bottom - u0, left - v0:right - v0] += \
                    self.cache[ty, tx][top - a:bottom - a, left - c:right - c]
        return u0, v0, values


def _check_ranges(options):
    if options.k_min is not None and options.k_max is not None:
        check_k_range(options.k_min, options.k_max)
    for k in (options.k_min, options.k_max):
        if k is not None and not 0.0 <= k <= 1.0:
            raise ShadingError(f"K_MIN and K_MAX must lie between 0 and 1, not {k}.")
    if (options.z_min is None) != (options.z_max is None):
        raise ShadingError("Give both Z_MIN and Z_MAX, or neither (then the raster's own range is used).")
    if options.z_min is not None:
        check_z_range(options.z_min, options.z_max)


def _k_range(info, options, z_range, cell_m, report):
    """The user's K_MIN and K_MAX; what is left empty, chosen so that the network sees slopes as steep as
    they are (where the model names its training relief), else the model's defaults."""
    if options.k_min is not None and options.k_max is not None:
        return options.k_min, options.k_max
    if info.training_relief_m is None:
        k_range = (info.k_min if options.k_min is None else options.k_min,
                   info.k_max if options.k_max is None else options.k_max)
        check_k_range(*k_range)
        return k_range
    k_min, k_max, rate = automatic_k_range(z_range, cell_m, info.training_relief_m, info.cell_size_m,
                                           options.k_min, options.k_max)
    check_k_range(k_min, k_max)
    steep = (z_range[1] - z_range[0]) * rate > k_max - k_min
    report.info(f"Relative elevation range K {k_min:.3g} to {k_max:.3g}, chosen from the terrain: elevations "
                f"{z_range[0]:.5g} to {z_range[1]:.5g} m on {cell_m:.4g} m cells, against the model's "
                f"{info.training_relief_m:.4g} m of relief on {info.cell_size_m:g} m cells: the network sees the "
                f"slopes as they are, exaggerated x{(cell_m / info.cell_size_m) ** EXAGGERATION_POWER:.2g} for "
                "the cell size" + (" (compressed to fit: this terrain has more relief than K 0 to 1 can hold)."
                                   if steep else "."))
    return k_min, k_max


def _cell_size_checks(cell_size, cells):
    """Refuse cells far finer than the DEM's: no terrain is added, only work."""
    native_m = min(cells.x_m, cells.y_m)
    if cell_size is not None and cell_size > 0 and cell_size * MAX_REFINEMENT < native_m:
        raise ShadingError(f"CELL_SIZE {cell_size:g} m is more than {MAX_REFINEMENT} times finer than the "
                           f"DEM's cells of {native_m:.4g} m: finer cells add no terrain, only hours of work. "
                           f"Choose at least {native_m / MAX_REFINEMENT:.4g} m, or leave CELL_SIZE empty.")


def _cell_size_warning(cells, cell_m, info):
    if cells.crs_kind == "none":
        return ("The raster has no coordinate reference system: its cell size cannot be checked against the "
                f"model's {info.cell_size_m:g} m; its cells are taken to be square. Assign a CRS to be sure.")
    ratio = cell_m / info.cell_size_m
    if ratio > CELL_SIZE_WARNING_RATIO or ratio < 1 / CELL_SIZE_WARNING_RATIO:
        return (f"The shading cells of {cell_m:.4g} m are more than {CELL_SIZE_WARNING_RATIO} times "
                f"{'coarser' if ratio > 1 else 'finer'} than the model's training cells of "
                f"{info.cell_size_m:g} m; expect a poor shading. Set CELL_SIZE closer to it.")
    return None


def _finished(plan, elevations, window, shading):
    """A window's shading with water and the tone controls applied, and which of its cells hold data
    (water does, unless it is to be nodata)."""
    block = (window.row, window.col, window.height, window.width)
    valid = elevations.valid(*block)
    if plan.tone is None:
        return shading, valid
    rows = np.arange(window.row - 1, window.row + window.height + 1)
    cols = np.arange(window.col - 1, window.col + window.width + 1)
    shading = plan.tone.apply(shading, sample_axes(elevations.read, rows, cols, elevations.height, elevations.width))
    if plan.water is not None:
        ids = plan.water.ids(*block)
        water = ids > 0
        shading[water] = plan.tone.water_tone(plan.water.levels[ids[water]])
        valid = valid & ~water if plan.water.nodata else valid | water
    return shading, valid


def _shade_windows(windows, shader, plan, elevations, writer, origin, report):
    """The block loop: shade the tiles each window needs, write the window, forget spent tiles.
    Windows are cells of the grid; the writer's raster starts at grid cell `origin` (row, col)."""
    last_use = {tile: i for i, (_, _, needed) in enumerate(windows) for tile in needed}
    inputs = shader.inputs(list(last_use))   # dicts keep the order of first need
    shaded, started = 0, time.perf_counter()
    try:
        for index, (window, polygon, needed) in enumerate(windows):
            for tile in needed:
                if tile not in shader.cache:
                    if report.cancelled():
                        raise Cancelled()
                    shader.cache[tile] = shader.shade(next(inputs))
                    shaded += 1
                    report.progress(shaded / len(last_use))
                    if shaded == 1 and len(last_use) > 1:
                        seconds = time.perf_counter() - started
                        report.info(f"The first tile took {seconds:.2f} s: about {seconds * len(last_use):.0f} s "
                                    f"for all {len(last_use)} tiles on this computer.")
            shading, valid = _finished(plan, elevations, window, shader.on_grid(needed, polygon, window))
            writer.write(dataclasses.replace(window, row=window.row - origin[0], col=window.col - origin[1]),
                         shading, valid)
            for tile in needed:
                if last_use[tile] == index:
                    del shader.cache[tile]
    finally:
        inputs.close()
    return len(last_use)


@dataclass
class ShadingPlan:
    """A run decided once for the whole raster, so that any process shades any area of it alike.

    Plain values (paths, numbers, the lattice): they travel to other processes as they are, and each
    opens the source and the model itself (shade_area). `all_windows`, the (window, lattice polygon,
    tiles it needs) of `area`, stays in the process that planned: it does not travel.
    """
    source: str          # the raster that is read: the DEM, or its copy resampled onto the grid
    band: int
    model_path: str      # the model file that runs (the int8 sibling where that was chosen)
    model_name: str
    azimuth: float
    grid: Grid
    projection: str
    cell_m: float
    scanned: tuple       # (lowest, highest elevation, nodata cells) of the source: its one scan
    z_range: tuple
    k_range: tuple
    rotation: Rotation
    tiles: TileGeometry
    window: int
    metadata: dict
    area: Window         # the cells shaded: the whole grid, or those of the extent asked for
    tone: Optional[Tone] = None     # the tone controls (and water's tone); None: the network's shading
    water: Optional[Water] = None
    all_windows: Optional[list] = None

    def __getstate__(self):
        return {**self.__dict__, "all_windows": None}

    @property
    def tile_count(self):
        return len({tile for _, _, needed in self.all_windows for tile in needed})

    def window_plan(self, area):
        """(window, lattice polygon, tiles it needs) for the windows of `area`, a Window of the grid."""
        plan = []
        for window in windows(area.height, area.width, self.window):
            window = dataclasses.replace(window, row=area.row + window.row, col=area.col + window.col)
            polygon = lattice_polygon(self.rotation, window)
            plan.append((window, polygon, tiles_for_window(self.tiles, polygon)))
        return plan

    def area_grid(self, area):
        """The grid of the cells of `area`."""
        grid = self.grid
        return dataclasses.replace(grid, x0=grid.x0 + area.col * grid.cell_x, y0=grid.y0 - area.row * grid.cell_y,
                                   width=area.width, height=area.height)


class _RegionBand:
    """A band read with its cells shifted: cell (r, c) is the band's (r - row, c - col). So a copy of a
    region of a raster reads in the whole raster's cells (row, col: the region's corner), and an area
    of a raster reads as a band of its own (minus the area's corner). Cells beyond the band fail to
    read (GDAL: access window out of range), never return other cells."""

    def __init__(self, band, row, col):
        self.band, self.row, self.col = band, row, col

    def ReadAsArray(self, col, row, cols, rows):  # noqa: N802 (GDAL's names, as Elevations reads bands)
        return self.band.ReadAsArray(col - self.col, row - self.row, cols, rows)

    def GetMaskBand(self):  # noqa: N802
        return _RegionBand(self.band.GetMaskBand(), self.row, self.col)


class PlannedElevations(Elevations):
    """Elevations as a process that shades one area sees them: lowest, highest and nodata cells from
    the plan's one scan of the whole raster (`scanned`), and holes filled only around `region` (a
    Window of the cells read; None: nothing is read, as in planning), in `workdir`. GDAL's fill looks
    at most FILL_DISTANCE cells away along rows and columns, so filling the region grown by that much
    gives its cells the values that the fill of the whole raster gives them."""

    def __init__(self, dataset, band_index, scanned, region=None, workdir=None):
        self._scanned, self._region = scanned, region
        super().__init__(dataset, band_index, workdir)

    def _range(self):
        return self._scanned

    def _fill(self, dataset, band_index, workdir):
        if self._region is None:
            return None
        region = self._region
        top, left = max(0, region.row - FILL_DISTANCE), max(0, region.col - FILL_DISTANCE)
        bottom = min(self.height, region.row + region.height + FILL_DISTANCE)
        right = min(self.width, region.col + region.width + FILL_DISTANCE)
        view = gdal.Translate("", dataset, format="VRT", bandList=[band_index],
                              srcWin=[left, top, right - left, bottom - top])
        self._keep.append(view)
        return _RegionBand(super()._fill(view, 1, workdir), top, left)


class _AreaScan(Elevations):
    """Planning's scan (Elevations._range) of one area of a band, read as a band of its own. It only
    scans: an area may lack data where the raster does not, and it fills nothing."""

    def __init__(self, band, area):   # not the base's, which would refuse an area without data
        self.band = _RegionBand(band, -area.row, -area.col)
        self.height, self.width = area.height, area.width


def scan_area(dataset, band_index, area):
    """(lowest, highest elevation, nodata cells) of the cells of `area` (a Window). The scan of a whole
    raster, split into areas, is their lowest lowest, highest highest and summed nodata cells."""
    return _AreaScan(dataset.GetRasterBand(band_index), area)._range()


def _reflected_span(low, high, size):
    """First and last cell that sampling between grid positions `low` and `high` reads, mirrored at the
    raster's edges (a cell more on each side, so rounding never leaves one out), and the edge cell
    that positions beyond the raster are reflected through."""
    positions = np.arange(math.floor(low) - 1, math.ceil(high) + 2)
    cells = np.concatenate([reflect(positions, size), np.clip(positions[[0, -1]], 0, size - 1)])
    return int(cells.min()), int(cells.max())


def read_region(plan, tiles):
    """The cells of the source (a Window) that shading lattice `tiles` reads."""
    t, spans = plan.tiles, []
    for ty, tx in tiles:
        corners = [np.array([k * t.step - t.border, k * t.step - t.border + t.input_size - 1], float) for k in (ty, tx)]
        rows, cols = plan.rotation.to_grid(*np.meshgrid(*corners, indexing="ij"))
        spans.append(_reflected_span(rows.min(), rows.max(), plan.grid.height)
                     + _reflected_span(cols.min(), cols.max(), plan.grid.width))
    top, bottom = min(s[0] for s in spans), max(s[1] for s in spans)
    left, right = min(s[2] for s in spans), max(s[3] for s in spans)
    return Window(top, left, bottom - top + 1, right - left + 1)


def plan_shading(input_path, output_path, model_path, options, report, workdir, scan=None):
    """Open the DEM and the model, check everything, and decide the run for the whole raster: the grid,
    the elevation range (one scan of every cell), the K range, the rotation, the tiles and the
    windows. A resampled copy of the DEM, and the filled one, go into `workdir`. Returns (plan, model,
    elevations): the model and the elevations open in this process.

    `scan(source, band, height, width)`, where given, scans the raster that is read instead of this
    process (e.g. split into areas over many, see scan_area) and returns (lowest, highest, nodata
    cells); then holes are not filled here but by each process that shades an area (shade_area)."""
    dataset = open_elevation(input_path, options.band)
    running = model_file(model_path, options.precision)
    refuse_overwriting(output_path, dataset, {model_path, running})
    _check_ranges(options)
    check_controls(options)
    model = load_model(running, device=options.device)
    info = model.info
    azimuth = info.light_azimuth if options.azimuth is None else options.azimuth
    report.info(f"Model: {info.name} ({model.path}); trained for light from {info.light_azimuth:g} degrees "
                f"on {info.cell_size_m:g} m cells. {model.describe_device()}")

    native, cells = native_grid(dataset), ground_cells(dataset)
    cell_size = options.cell_size
    if cell_size is None and options.map_scale is not None:
        cell_size, reason = cell_size_from_scale(options.map_scale, min(cells.x_m, cells.y_m))
        report.info(reason)
    _cell_size_checks(cell_size, cells)
    grid = shading_grid(native, cells, cell_size)
    cell_m = metres_per_cell(grid, native, cells)
    warning = _cell_size_warning(cells, cell_m, info)
    if warning:
        report.warning(warning)
    report.info(f"Cells: {cells.x_m:.4g} x {cells.y_m:.4g} m ({cells.crs_kind} CRS); shading on "
                f"{grid.width} x {grid.height} cells of {cell_m:.4g} m.")
    if min(grid.width, grid.height) < SMALLEST_MEANINGFUL:
        report.warning(f"The raster is only {grid.width} x {grid.height} cells: too small for the network to see "
                       f"landforms (it needs at least {SMALLEST_MEANINGFUL} cells a side, better a few hundred); "
                       "expect a shading with little meaning. Shade a larger area or use finer cells.")

    source = (dataset, options.band) if grid == native else (resampled(dataset, options.band, grid, workdir), 1)
    source_path = source[0].GetDescription()
    if scan is None:
        elevations = Elevations(*source, workdir)
    else:
        elevations = PlannedElevations(*source, scan(source_path, source[1], grid.height, grid.width))
    if options.water is not None:
        elevations.water = _water(options, grid, dataset.GetProjection(), elevations, workdir, report)
    z_range = (elevations.z_min, elevations.z_max) if options.z_min is None else (options.z_min, options.z_max)
    k_range = _k_range(info, options, z_range, cell_m, report)
    report.info(f"Elevations {elevations.z_min:.6g} to {elevations.z_max:.6g}; normalised from "
                f"[{z_range[0]:.6g}, {z_range[1]:.6g}] to [{k_range[0]:g}, {k_range[1]:g}]"
                + (f"; {elevations.missing} nodata cells filled before shading." if elevations.missing else "."))
    if elevations.z_min == elevations.z_max and options.z_min is None:
        report.warning("The raster is flat (one elevation everywhere): it shades as an even grey.")

    # the raster starts far enough into the lattice that its edges need no neighbouring tile
    rotation = Rotation(azimuth - info.light_azimuth, grid.height, grid.width,
                        margin=options.blend + SAMPLING_MARGIN)
    tiles = choose_tiles(info, options, rotation, grid.height, grid.width)
    report.info(f"Light from {azimuth:g} degrees (the DEM turned {rotation.angle:g} degrees); tiles of "
                f"{tiles.input_size} cells shading their central {tiles.output_size}, blended over {tiles.blend}.")
    metadata = {"TIFFTAG_SOFTWARE": "Neural Hillshade", "TIFFTAG_COPYRIGHT": info.attribution,
                "NEURAL_HILLSHADE_MODEL": info.name, "NEURAL_HILLSHADE_MODEL_FILE": os.path.basename(model.path),
                "NEURAL_HILLSHADE_AZIMUTH": f"{azimuth:g}",
                "NEURAL_HILLSHADE_K_RANGE": f"{k_range[0]:g} {k_range[1]:g}",
                "NEURAL_HILLSHADE_Z_RANGE": f"{z_range[0]:.8g} {z_range[1]:.8g}",
                "NEURAL_HILLSHADE_CELL_SIZE_M": f"{cell_m:.6g}"}
    tone = Tone.of(options, model, z_range, k_range, azimuth, cell_m, needed=elevations.water is not None)
    if tone is not None:
        report.info(_describe_tone(tone, elevations.water))
    area = _extent_area(options.extent, grid)
    plan = ShadingPlan(source_path, source[1], model.path, info.name, azimuth, grid,
                       dataset.GetProjection(), cell_m, (elevations.z_min, elevations.z_max, elevations.missing),
                       z_range, k_range, rotation, tiles, options.window, metadata, area, tone, elevations.water)
    plan.all_windows = plan.window_plan(area)
    part = "" if area.size == grid.width * grid.height else \
        f" (the extent: columns {area.col}-{area.col + area.width - 1}, rows {area.row}-{area.row + area.height - 1})"
    report.info(f"Shading {area.size:,} cells{part}: {plan.tile_count} tiles, "
                f"{plan.tile_count * tiles.input_size ** 2:,} cells computed by the network (the time it takes "
                "follows from the first tile).")
    return plan, model, elevations


def _water(options, grid, projection, elevations, workdir, report):
    water = water_bodies(options.water, options.water_layer, options.water_nodata, grid, projection, elevations,
                         workdir, report.cancelled)
    if water is None:
        report.warning(f"No polygon of WATER {options.water} lies on the DEM: nothing is shaded as water. Check "
                       "that the polygons cover the DEM's area.")
    else:
        levels = ", ".join(f"{level:.5g}" for level in water.levels[1:7]) + (", ..." if len(water.levels) > 7 else "")
        report.info(f"Water: {len(water.levels) - 1} bodies from {options.water}, flattened to their shore "
                    f"level ({levels} m) and drawn as " + ("nodata." if water.nodata else "one even tone."))
    return water


def _describe_tone(tone, water):
    parts = [f"{name.upper()} {getattr(tone, name):g}" for name, neutral in NEUTRAL.items()
             if getattr(tone, name) != neutral]
    return (f"Tone: {', '.join(parts) or 'as the network draws it'}; flat land's tone "
            f"{min(tone.flat):.2f}-{max(tone.flat):.2f} stays as it is" + (" (water takes it)." if water else "."))


def _cell_edge(position, outwards):
    """The cell edge at `position` (in cells), rounded `outwards` (math.floor or math.ceil); a position
    within a millionth of a cell of an edge is that edge (an extent copied from a grid's corners carries
    the rounding of its arithmetic)."""
    nearest = round(position)
    return nearest if abs(position - nearest) < 1e-6 else outwards(position)


def _extent_area(extent, grid):
    """The Window of the grid's cells that meet `extent` (x_min, y_min, x_max, y_max, in the grid's
    CRS); the whole grid for None."""
    if extent is None:
        return Window(0, 0, grid.height, grid.width)
    x_min, y_min, x_max, y_max = extent
    if not (x_min < x_max and y_min < y_max):
        raise ShadingError(f"EXTENT {extent} is empty: give x min < x max and y min < y max, in the DEM's CRS.")
    col0 = max(0, _cell_edge((x_min - grid.x0) / grid.cell_x, math.floor))
    col1 = min(grid.width, _cell_edge((x_max - grid.x0) / grid.cell_x, math.ceil))
    row0 = max(0, _cell_edge((grid.y0 - y_max) / grid.cell_y, math.floor))
    row1 = min(grid.height, _cell_edge((grid.y0 - y_min) / grid.cell_y, math.ceil))
    if col0 >= col1 or row0 >= row1:
        bounds = ", ".join(f"{b:.6g}" for b in grid.bounds)
        raise ShadingError(f"EXTENT {', '.join(f'{e:.6g}' for e in extent)} does not meet the DEM, which covers "
                           f"{bounds} (x min, y min, x max, y max in its CRS). Choose an extent on the DEM.")
    return Window(row0, col0, row1 - row0, col1 - col0)


def write_shading(plan, model, elevations, windows, path, area, report):
    """Shade `windows` of `area` (a Window of the grid) into an 8-bit GeoTIFF of the area at `path`,
    which appears only when complete. Returns (the file written, the tiles shaded)."""
    writer = ShadingWriter(path, plan.area_grid(area), plan.projection, plan.metadata)
    try:
        shader = TileShader(model, elevations, plan.rotation, plan.tiles, plan.z_range, plan.k_range)
        tile_count = _shade_windows(windows, shader, plan, elevations, writer, (area.row, area.col), report)
        writer.commit()
    except BaseException:
        writer.discard()
        raise
    return writer.path, tile_count


def shade_area(plan, model, area, path):
    """Shade the cells of `area` (a Window of the plan's grid) into their own GeoTIFF at `path`,
    reading only the cells of the source its tiles need: one task of a run split over processes.
    `model` is the plan's model file, loaded in this process. Returns (the file written, the tiles
    shaded); a tile that several areas need is shaded by each."""
    with gdal_exceptions(), tempfile.TemporaryDirectory(prefix="neural_hillshade_") as workdir:
        area_windows = plan.window_plan(area)
        return write_shading(plan, model, _area_elevations(plan, area_windows, workdir), area_windows, path, area,
                             Report())


def _area_elevations(plan, area_windows, workdir):
    """The elevations that shading `area_windows` needs: only their cells read, and holes filled there."""
    region = read_region(plan, {tile for _, _, needed in area_windows for tile in needed})
    elevations = PlannedElevations(open_elevation(plan.source, plan.band), plan.band, plan.scanned, region, workdir)
    elevations.water = plan.water
    return elevations


def _scan_here(source, band, height, width):
    return scan_area(gdal.Open(source), band, Window(0, 0, height, width))


def plan_here(input_path, output_path, model_path, options, report, workdir):
    """plan_shading for a run that this process shades (see write_shading): the elevations of the
    whole raster, or for a preview (an extent) of only the cells its tiles need, filled there."""
    scan = _scan_here if options.extent is not None else None
    plan, model, elevations = plan_shading(input_path, output_path, model_path, options, report, workdir, scan)
    if scan is not None:
        elevations = _area_elevations(plan, plan.all_windows, workdir)
    return plan, model, elevations


def shade_dem(input_path, output_path, model_path, options=None, report=None):
    """Shade band `options.band` of a DEM into an 8-bit GeoTIFF; returns a ShadeResult."""
    options, report = options or ShadeOptions(), report or Report()
    started = time.perf_counter()
    with gdal_exceptions(), tempfile.TemporaryDirectory(prefix="neural_hillshade_") as workdir:
        plan, model, elevations = plan_here(input_path, output_path, model_path, options, report, workdir)
        path, tile_count = write_shading(plan, model, elevations, plan.all_windows, output_path, plan.area, report)
    seconds = time.perf_counter() - started
    report.info(f"Shaded {tile_count} tiles in {seconds:.2f} s; wrote {path}.")
    return ShadeResult(path, plan.model_name, plan.azimuth, plan.k_range, plan.z_range, plan.cell_m, seconds)
