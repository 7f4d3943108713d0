"""A run decided once for the whole raster (plan_shading), and the checks and log lines of deciding.

The plan is plain values (paths, numbers, the lattice): it travels to other processes as it is, and
each opens the source and the model itself, so that any process shades any area of the grid alike.
"""
import os
from dataclasses import dataclass
from typing import Optional

from .dem_checks import DemFile
from .elevation_unit import check_z_factor, elevation_unit
from .errors import ShadingError
from .grid import Grid, ground_cells, metres_per_cell, native_grid, refuse_too_coarse, shading_grid
from .normalise import EXAGGERATION_POWER, automatic_k_range, check_k_range, check_z_range
from .parameter_table import CELL_SIZE_WARNING_RATIO, MAX_REFINEMENT
from .parameters import named, parameter_named
from .raster_io import FILLED, PlannedElevations, filled_bytes, filled_region, resampled, shading_space
from .rotation import Rotation
from .scale import cell_size_from_scale
from .space import check_space, disk_space_checked
from .tiling import (EXTENT_CONTEXT, SAMPLING_MARGIN, TileGeometry, area_windows, choose_tiles, pooling_blend,
                     read_region)
from .tone import NEUTRAL, Tone, check_controls, flat_tones_meanwhile
from .water import Water, water_bodies
from .windows import Window, from_bounds, window_grid

SMALLEST_MEANINGFUL = 32    # cells a side below which the network sees too little terrain
WATER_MASK_BYTES = 4        # a cell of the water mask on the grid (water.py's, 32 bits) at most
WATER_MASK = "the water mask"


@dataclass(frozen=True)
class RunFiles:
    """Where a run writes, so that its space is checked as a whole before the work: the shading (its
    file or, on a cluster, its blocks) in `shading`; the DEM's copy with its holes filled in `filled`
    (None: by the processes that shade, on their own disks); the water mask in the run's folder; and
    the files that the caller makes of the shading beside it, (bytes a cell at most, what) each."""
    shading: str
    filled: Optional[str] = None
    made_of_shading: tuple = ()


@dataclass(frozen=True)
class ShadingPlan:
    dem: DemFile         # the DEM, whose cells a failed read names
    source: str          # the raster that is read: the DEM, or a warped VRT of it on the grid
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
    window: int          # output cells per side of a window of the block loop
    metadata: dict
    area: Window         # the cells shaded: the whole grid, or those of the extent asked for
    tile_count: int      # the lattice tiles that shading `area` in one process shades
    tone: Optional[Tone] = None     # the tone controls (and water's tone); None: the network's shading
    water: Optional[Water] = None

    def windows_of(self, area):
        """(window, lattice polygon, tiles it needs) for the windows of `area`, a Window of the grid."""
        return area_windows(self.rotation, self.tiles, area, self.window)

    def read_region(self, needed):
        """The cells of the source (a Window) that shading the lattice tiles `needed` reads."""
        return read_region(self.rotation, self.tiles, self.grid.height, self.grid.width, needed)

    def area_grid(self, area):
        """The grid of the cells of `area`."""
        return window_grid(self.grid, area)


def check_options(options):
    """Refuse ranges and controls that cannot be shaded, before any work."""
    if options.k_min is not None and options.k_max is not None:
        check_k_range(options.k_min, options.k_max)
    for name in ("k_min", "k_max"):
        k, low, high = getattr(options, name), parameter_named(name).minimum, parameter_named(name).maximum
        if k is not None and not low <= k <= high:
            raise ShadingError(f"{named('k_min')} and {named('k_max')} must lie between {low:g} and {high:g}, "
                               f"not {k}.")
    if (options.z_min is None) != (options.z_max is None):
        raise ShadingError(f"Give both {named('z_min')} and {named('z_max')}, or neither (then the raster's own "
                           "range is used).")
    if options.z_min is not None:
        check_z_range(options.z_min, options.z_max)
    check_z_factor(options.z_factor)
    check_controls(options)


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
    """Refuse a cell size that is no size, or cells far finer than the DEM's: no terrain is added, only work."""
    if cell_size is not None and not cell_size > 0:
        raise ShadingError(f"{named('cell_size')} must be a positive number of metres, not {cell_size}; leave it "
                           "empty to shade at the raster's own resolution.")
    native_m = min(cells.x_m, cells.y_m)
    if cell_size is not None and cell_size * MAX_REFINEMENT < native_m:
        raise ShadingError(f"{named('cell_size')} {cell_size:g} m is more than {MAX_REFINEMENT} times finer than "
                           f"the DEM's cells of {native_m:.4g} m: finer cells add no terrain, only hours of work. "
                           f"Choose at least {native_m / MAX_REFINEMENT:.4g} m, or leave {named('cell_size')} "
                           "empty.")


def _cell_size_warning(cells, cell_m, info):
    if cells.crs_kind == "none":
        return ("The raster has no coordinate reference system: its cell size cannot be checked against the "
                f"model's {info.cell_size_m:g} m; its cells are taken to be square. Assign a CRS to be sure.")
    ratio = cell_m / info.cell_size_m
    if ratio > CELL_SIZE_WARNING_RATIO or ratio < 1 / CELL_SIZE_WARNING_RATIO:
        return (f"The shading cells of {cell_m:.4g} m are more than {CELL_SIZE_WARNING_RATIO} times "
                f"{'coarser' if ratio > 1 else 'finer'} than the model's training cells of "
                f"{info.cell_size_m:g} m; expect a poor shading. Set {named('cell_size')} closer to it.")
    return None


def _grid(dataset, options, info, report):
    """The shading grid and its cells' side in metres, from CELL_SIZE or MAP_SCALE, checked."""
    native, cells = native_grid(dataset), ground_cells(dataset)
    cell_size, map_scale = options.cell_size, None
    if cell_size is None and options.map_scale is not None:
        cell_size, reason = cell_size_from_scale(options.map_scale, min(cells.x_m, cells.y_m))
        map_scale = options.map_scale if cell_size else None   # the scale chose the cells
        report.info(reason)
    _cell_size_checks(cell_size, cells)
    grid = shading_grid(native, cells, cell_size)
    refuse_too_coarse(grid, native, cells, cell_size, map_scale)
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
    return grid, native, cell_m


def _water(options, grid, projection, elevations, workdir, report):
    with disk_space_checked(workdir, WATER_MASK_BYTES * grid.width * grid.height, WATER_MASK):
        water = water_bodies(options.water, options.water_layer, options.water_nodata, grid, projection, elevations,
                             workdir, report.cancelled)
    if water is None:
        report.warning(f"No polygon of {named('water')} {options.water} lies on the DEM: nothing is shaded as "
                       "water. Check that the polygons cover the DEM's area.")
    else:
        levels = ", ".join(f"{level:.5g}" for level in water.levels[1:7]) + (", ..." if len(water.levels) > 7 else "")
        report.info(f"Water: {len(water.levels) - 1} bodies from {options.water}, flattened to their shore "
                    f"level ({levels} m) and drawn as " + ("nodata." if water.nodata else "one even tone."))
    return water


def _source(dataset, options, grid, native, workdir, scan, cache, report):
    """(the source read, its band, the DEM's scan), where elevations enter the run, in metres: the DEM, or
    a VRT of it resampled onto the grid or converted to metres (see raster_io.resampled, elevation_unit).
    The scan, by scan(path, band, height, width), is of the DEM's own cells: the whole DEM's elevation
    range, whatever the cells and the extent shaded, so that a preview or a view of the canvas has the
    tones of the whole run. `cache`: a ShadingCache that keeps the scan and the pyramid, or None."""
    raster = (dataset.GetDescription(), options.band, native.height, native.width)
    unit = elevation_unit(dataset, options.band, options.z_factor)
    scanned = unit.in_metres(cache.scan(*raster, scan) if cache else scan(*raster), report)
    pyramid = cache and cache.pyramid(dataset, options.band, native, grid)
    if grid == native and unit.metres == 1:
        return dataset, options.band, scanned
    return resampled(dataset, options.band, grid, workdir, pyramid, unit.metres), 1, scanned


def _burnt_water(dataset, options, grid, source, scanned, workdir, report, cache):
    """The water on the grid (None: no WATER, or none on the DEM), burnt into `workdir`, or once into the
    folder of `cache` (a ShadingCache) for the runs after."""
    if options.water is None:
        return None
    elevations = PlannedElevations(*source, DemFile.of(dataset, options.band), scanned)   # reads only the shores
    burn = lambda folder: _water(options, grid, dataset.GetProjection(), elevations, folder, report)  # noqa: E731
    return cache.water(dataset.GetDescription(), options, grid, burn) if cache else burn(workdir)


def _check_space(files, workdir, grid, area, region, missing, water):
    """The files of the run checked together before the work (space.check_space): the shading, what the
    caller makes of it, the DEM's copy with its holes filled (where it has `missing` cells) and the
    water mask (where `water` is burnt for this run: a cache keeps its own)."""
    needed = [(files.shading, *shading_space(area.height, area.width))]
    needed += [(files.shading, per_cell * area.size, what) for per_cell, what in files.made_of_shading]
    if files.filled and missing:
        top, left, bottom, right = filled_region(region, grid.height, grid.width)
        needed.append((files.filled, filled_bytes(bottom - top, right - left), FILLED))
    if water:
        needed.append((workdir, WATER_MASK_BYTES * grid.width * grid.height, WATER_MASK))
    check_space(needed)


def _ranges(info, options, scanned, cell_m, report):
    """(z range, k range) of the run, and what they mean in the log."""
    z_min, z_max, missing = scanned
    z_range = (z_min, z_max) if options.z_min is None else (options.z_min, options.z_max)
    k_range = _k_range(info, options, z_range, cell_m, report)
    report.info(f"Elevations {z_min:.6g} to {z_max:.6g}; normalised from "
                f"[{z_range[0]:.6g}, {z_range[1]:.6g}] to [{k_range[0]:g}, {k_range[1]:g}]"
                + (f"; {missing} nodata cells filled before shading." if missing else "."))
    if z_min == z_max and options.z_min is None:
        report.warning("The raster is flat (one elevation everywhere): it shades as an even grey.")
    return z_range, k_range


def _describe_tone(tone, water):
    parts = [f"{named(name)} {getattr(tone, name):g}" for name, neutral in NEUTRAL.items()
             if getattr(tone, name) != neutral]
    return (f"Tone: {', '.join(parts) or 'as the network draws it'}; flat land's tone "
            f"{min(tone.flat):.2f}-{max(tone.flat):.2f} stays as it is" + (" (water takes it)." if water else "."))


def _metadata(info, model, azimuth, z_range, k_range, cell_m):
    return {"TIFFTAG_SOFTWARE": "Neural Hillshade", "TIFFTAG_COPYRIGHT": info.attribution,
            "NEURAL_HILLSHADE_MODEL": info.name, "NEURAL_HILLSHADE_MODEL_FILE": os.path.basename(model.path),
            "NEURAL_HILLSHADE_AZIMUTH": f"{azimuth:g}",
            "NEURAL_HILLSHADE_K_RANGE": f"{k_range[0]:g} {k_range[1]:g}",
            "NEURAL_HILLSHADE_Z_RANGE": f"{z_range[0]:.8g} {z_range[1]:.8g}",
            "NEURAL_HILLSHADE_CELL_SIZE_M": f"{cell_m:.6g}"}


def _lattice(info, options, azimuth, grid, area, report):
    """The light's rotation and the tiles, both fitted to the area shaded (a Window of the grid): the
    area starts far enough into the lattice that its edges need no neighbouring tile, and a preview or
    a view of the canvas needs only the tiles its own size needs."""
    margin = pooling_blend(info, options.blend) + SAMPLING_MARGIN
    extent = area.size < grid.width * grid.height
    if extent:   # an extent's edges see the terrain beyond, as the whole run does
        margin += EXTENT_CONTEXT
    rotation = Rotation(azimuth - info.light_azimuth, grid.height, grid.width, margin=margin, area=area)
    tiles = choose_tiles(info, options, rotation, area, fitted=extent)
    report.info(f"Light from {azimuth:g} degrees (the DEM turned {rotation.angle:g} degrees); tiles of "
                f"{tiles.shape} cells shading all but a border of {tiles.border}, blended over {tiles.blend}.")
    return rotation, tiles


def _describe_area(area, grid, tile_count, tiles):
    part = "" if area.size == grid.width * grid.height else \
        f" (the extent: columns {area.col}-{area.col + area.width - 1}, rows {area.row}-{area.row + area.height - 1})"
    return (f"Shading {area.size:,} cells{part}: {tile_count} tile{'s' * (tile_count != 1)}, {tile_count * tiles.cells:,} cells "
            "computed by the network (the time it takes follows from the first tile).")


def plan_shading(dataset, model, options, report, workdir, files, scan, cache=None):
    """Decide the run for the whole raster of `dataset` (open_elevation) with `model` (load_model), both
    checked: the grid, the elevation range, the K range, the rotation, the tiles and the area, and the
    space of the run's `files` (RunFiles) before it writes any. The warped VRT of a resampled DEM, and
    the water's raster, go into `workdir`. `scan(path, band, height, width)` scans the DEM (in this
    process or split over many, see raster_io.scan_area) and returns (lowest, highest elevation, nodata
    cells). `cache`: a ShadingCache that keeps the scan, the DEM's pyramid and the water between runs,
    or None. Returns the ShadingPlan."""
    info = model.info
    azimuth = info.light_azimuth if options.azimuth is None else options.azimuth
    report.info(f"Model: {info.name} ({model.path}); trained for light from {info.light_azimuth:g} degrees "
                f"on {info.cell_size_m:g} m cells. {model.describe_device()}")
    flat = flat_tones_meanwhile(model, options)
    grid, native, cell_m = _grid(dataset, options, info, report)
    source, band, scanned = _source(dataset, options, grid, native, workdir, scan, cache, report)
    z_range, k_range = _ranges(info, options, scanned, cell_m, report)
    area = from_bounds(options.extent, grid)
    rotation, tiles = _lattice(info, options, azimuth, grid, area, report)
    needed = {tile for _, _, needed in area_windows(rotation, tiles, area, options.window) for tile in needed}
    _check_space(files, workdir, grid, area, read_region(rotation, tiles, grid.height, grid.width, needed),
                 scanned[2], options.water is not None and cache is None)
    water = _burnt_water(dataset, options, grid, (source, band), scanned, workdir, report, cache)
    tone = Tone.of(options, flat, z_range, k_range, azimuth, cell_m, needed=water is not None)
    if tone is not None:
        report.info(_describe_tone(tone, water))
    report.info(_describe_area(area, grid, len(needed), tiles))
    return ShadingPlan(dem=DemFile.of(dataset, options.band), source=source.GetDescription(), band=band,
                       model_path=model.path, model_name=info.name, azimuth=azimuth, grid=grid,
                       projection=dataset.GetProjection(), cell_m=cell_m, scanned=scanned, z_range=z_range,
                       k_range=k_range, rotation=rotation, tiles=tiles, window=options.window,
                       metadata=_metadata(info, model, azimuth, z_range, k_range, cell_m), area=area,
                       tile_count=len(needed), tone=tone, water=water)
