"""The core's public face: shade a DEM file with a relief-shading model, in one process or split
into areas over many. The adapters (the Processing algorithm, the command line, its cluster runner)
import the core through this module (re-exported by the package) and nothing under it.

A run is opened and checked (the DEM, the model), planned once for the whole raster (plan.py: the
grid, the elevation and K ranges, the light's rotation and the tile lattice), then the windows of an
area are shaded by the window loop (window_loop.py). Because the lattice is global, any area of the grid
can be shaded apart from the rest (shade_area) and its cells come out as the whole run makes them:
shade_dem shades the plan's area in one process, the cluster runner splits it over many.
"""
import contextlib
import dataclasses
import os
import tempfile
import time
from dataclasses import dataclass

from .blocks import lattice_blocks
from .cache import ShadingCache
from .colour import Colouring, ColourResult, colour_shading
from .colour_parameters import COLOUR_PARAMETERS, colour_run_parameters
from .colour_tables import ColourTable, read_colour_table, shipped_colour_tables
from .dem_checks import open_elevation, refuse_overwriting
from .errors import Cancelled, ShadingError, letting_go_on_failure
from .model import DEFAULT_MODEL, DEVICES, PRECISIONS, choose_model, load_model, model_file, shipped_models
from .onnxruntime_install import (find_python, install_folder_from, install_hint, onnxruntime_requirements,
                                  python_candidates)
from .parameters import PARAMETERS, SHELL, group, named, naming, parameter_named
from .plan import RunFiles, ShadingPlan, check_options, plan_shading
from .raster_io import PlannedElevations, gdal_exceptions, scan_area
from .space import check_free_space, disk_space_checked
from .window_loop import write_shading
from .windows import Window, cut

__all__ = ["COLOUR_PARAMETERS", "Cancelled", "ColourResult", "ColourTable", "Colouring", "DEFAULT_MODEL", "DEVICES",
           "PARAMETERS", "PRECISIONS", "Report", "SHELL", "ShadeOptions", "ShadeResult", "ShadingCache", "ShadingError",
           "ShadingPlan", "Window", "check_free_space", "choose_model", "colour_dem", "colour_run_parameters", "cut",
           "disk_space_checked", "find_python", "gdal_exceptions", "group", "install_folder_from", "install_hint",
           "lattice_blocks", "load_colour_table", "load_model", "named", "naming", "onnxruntime_requirements",
           "parameter_named", "plan_run", "python_candidates", "scan_block", "shade_area", "shade_dem",
           "shipped_colour_tables", "shipped_models"]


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


# the options of a run: a field for each parameter of the table (parameter_table.py) that is one
ShadeOptions = dataclasses.make_dataclass(
    "ShadeOptions", [(p.name, p.python_type, dataclasses.field(default=p.default)) for p in PARAMETERS if p.option])
ShadeOptions.__module__ = __name__   # where pickle finds it
ShadeOptions.__doc__ = "The options of a run; left out (None), each takes the default its parameter names."


@dataclass
class ShadeResult:
    path: str
    model: str
    azimuth: float
    k_range: tuple
    z_range: tuple
    cell_size_m: float
    seconds: float


def _open(input_path, output_path, model_path, options, cache=None):
    """The DEM and the model of a run, (dataset, model), checked before any work is done."""
    dataset = open_elevation(input_path, options.band)
    running = model_file(model_path, options.precision)
    refuse_overwriting(output_path, dataset, {model_path, running})
    check_options(options)
    load = lambda: load_model(running, device=options.device)   # noqa: E731
    return dataset, (cache.model(running, options.device, load) if cache else load())


@letting_go_on_failure
def scan_block(source, band, area):
    """(lowest, highest elevation, nodata cells) of the cells of `area` (a Window) of band `band` of the
    raster at `source`: one part of a plan's scan, split over processes."""
    with gdal_exceptions():
        return scan_area(open_elevation(source, band), band, area)


def _scan_here(source, band, height, width):
    return scan_block(source, band, Window(0, 0, height, width))


@letting_go_on_failure
def plan_run(input_path, output_path, model_path, options, report, workdir, scan=None, made_of_shading=()):
    """The ShadingPlan of a run whose areas other processes shade (shade_area) into `workdir`: the DEM
    and the model opened and checked, the run decided (plan.plan_shading; `scan` by default in this
    process). `made_of_shading`: what the caller makes of the shading in `workdir`, (bytes a cell at
    most, what) each, for the check of the run's space before the work."""
    with gdal_exceptions():
        dataset, model = _open(input_path, output_path, model_path, options)
        return plan_shading(dataset, model, options, report, workdir, RunFiles(workdir, None, made_of_shading),
                            scan or _scan_here)


def _run_folder(workdir):
    # hidden, as a run's own folder: a line about its disk names the folder that holds it (space.py)
    return contextlib.nullcontext(workdir) if workdir else tempfile.TemporaryDirectory(prefix=".neural_hillshade_")


@letting_go_on_failure
def shade_area(plan, model, area, path, report=None, workdir=None, cache=None, colouring=None):
    """Shade the cells of `area` (a Window of the plan's grid) into their own GeoTIFF at `path`, reading
    only the cells of the source its tiles need and filling holes there (in `workdir`, by default a
    folder of its own; with `cache`, a ShadingCache, only near the holes and once for the runs after).
    `model` is the plan's model file, loaded in this process. With `colouring` (a Colouring of a table
    over the plan's z_range, the same for every area), the colour relief in RGBA. Returns (the file
    written, the tiles shaded); a tile that several areas need is shaded by each."""
    with gdal_exceptions(), _run_folder(workdir) as folder:
        area_windows = plan.windows_of(area)
        region = plan.read_region({tile for _, _, needed in area_windows for tile in needed})
        elevations = PlannedElevations(open_elevation(plan.source, plan.band), plan.band, plan.dem, plan.scanned,
                                       region, folder, plan.water, cache)
        return write_shading(plan, model, elevations, area_windows, path, area, report or Report(), colouring)


@letting_go_on_failure
def load_colour_table(colours):
    """The ColourTable of `colours`: a shipped table's name (shipped_colour_tables), a PNG or a CSV of
    colour reference points; one that cannot be read is said in one sentence (ShadingError)."""
    with gdal_exceptions():
        return read_colour_table(colours)


def _table(colours):
    return colours if isinstance(colours, ColourTable) else load_colour_table(colours)


@letting_go_on_failure
def shade_dem(input_path, output_path, model_path, options=None, report=None, folder=None, cache=None,
              made_of_shading=(), colours=None):
    """Shade band `options.band` of a DEM into an 8-bit GeoTIFF at `output_path`; returns a ShadeResult.
    `folder`: the caller's run folder, which takes the temporary files and the shading itself
    (folder/shading.tif) for the caller to move to `output_path`; by default a temporary folder.
    `cache`: a ShadingCache kept between runs (the live view's), so that a run repeats no work of the last.
    `made_of_shading`: what the caller makes of the shading in `folder`, (bytes a cell at most, what)
    each, for the check of the run's space before the work. `colours` (a ColourTable, or what
    load_colour_table reads): the colour relief instead, in RGBA, over the run's elevation range."""
    options, report = options or ShadeOptions(), report or Report()
    started = time.perf_counter()
    table = None if colours is None else _table(colours)   # a table that cannot be read stops before the work
    with gdal_exceptions(), _run_folder(folder) as workdir:
        dataset, model = _open(input_path, output_path, model_path, options, cache)
        target = output_path if folder is None else os.path.join(folder, "shading.tif")
        files = RunFiles(os.path.dirname(os.path.abspath(target)), workdir, made_of_shading)
        plan = plan_shading(dataset, model, options, report, workdir, files, _scan_here, cache)
        colouring = None if table is None else Colouring(table, plan.z_range)
        path, tile_count = shade_area(plan, model, plan.area, target, report, workdir, cache, colouring)
    seconds = time.perf_counter() - started
    report.info(f"Shaded {tile_count} tiles in {seconds:.2f} s" + (f"; wrote {path}." if folder is None else "."))
    return ShadeResult(path, plan.model_name, plan.azimuth, plan.k_range, plan.z_range, plan.cell_m, seconds)


@letting_go_on_failure
def colour_dem(input_path, output_path, colours="swiss", model_path=None, options=None, shading=None, report=None,
               cache=None, folder=None):
    """The colour relief of band `options.band` of a DEM: an RGBA GeoTIFF at `output_path`, each cell in the
    colour of `colours` (a ColourTable, or what load_colour_table reads) at its grey and elevation. The grey
    shading at `shading` (on its grid), or with `shading` None the DEM shaded first by shade_dem with
    `model_path`, `options` and `cache`, in the same run. `folder`: the caller's run folder, as shade_dem
    takes it (the colour relief in folder/shading.tif, for the caller to move). Returns a ColourResult."""
    options, report, table = options or ShadeOptions(), report or Report(), _table(colours)
    if shading is None:
        result = shade_dem(input_path, output_path, model_path, options, report, folder, cache, colours=table)
        return ColourResult(result.path, table.name, result.z_range, result.seconds, result)
    with gdal_exceptions(), _run_folder(folder) as workdir:
        target = None if folder is None else os.path.join(folder, "shading.tif")
        return colour_shading(shading, input_path, output_path, table, options, report, workdir, target)
