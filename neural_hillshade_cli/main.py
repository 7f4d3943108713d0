"""The command `neural-hillshade DEM OUTPUT` (and `neural-hillshade colour DEM OUTPUT`, colour_command.py):
its options, messages, exit status, and the run."""
import contextlib
import functools
import os
import shutil
import signal
import sys
import tempfile
import time

from osgeo import gdal

from relief_shading_plugin.core import (PARAMETERS, SHELL, Colouring, Report, ShadeOptions, ShadingError, choose_model,
                                        colour_dem, disk_space_checked, naming, plan_run, shade_dem, shipped_models)

from . import colour_command, options
from .cog import RGBA, assemble, mosaic, write_here

gdal.UseExceptions()

PROG = "neural-hillshade"
BAD_INPUT, FAILED, CANCELLED = options.BAD_INPUT, 1, 130
BAR = 40   # characters of the progress bar on a terminal
# what the COG takes beside the shading, in bytes a cell and band of it at most: the overviews the squares
# make (a third) and the COG (its tiles and overviews, 4/3); on a cluster also the squares' own tiles of
# the full resolution, where blocks do not start on the COG's tiles (1)
COG = "the Cloud-Optimized GeoTIFF with the files it is made of"
COG_HERE, COG_ON_A_CLUSTER = 1 / 3 + 4 / 3, 1 / 3 + 4 / 3 + 1

DESCRIPTION = """\
Draws a Swiss-style relief shading of an elevation model (DEM) with a neural network trained on
swisstopo's hand-drawn relief: it generalises the terrain, turns the light to model each landform
and gives high mountains more contrast than lowlands. OUTPUT is a Cloud-Optimized GeoTIFF on the
DEM's grid and in its CRS: grey levels 1 (darkest) to 255 (white), 0 where the DEM has no data,
with overviews. Put it above your map in Multiply blend mode."""

EPILOG = """\
examples:
  neural-hillshade dem.tif shading.tif
  neural-hillshade --azimuth 135 --cell-size 50 dem.tif shading.tif
  neural-hillshade --k-min 0 --k-max 0.2 lowland.tif soft.tif
  neural-hillshade --map-scale 250000 --aerial-perspective 0.4 --water lakes.gpkg alps.tif shading.tif
  neural-hillshade --extent 2600000 1190000 2610000 1200000 --contrast 1.3 dem.vrt preview.tif
  neural-hillshade --workers 8 big_dem.vrt shading.tif
  neural-hillshade --scheduler tcp://10.0.0.1:8786 /vsicurl/https://example.org/dem.tif /shared/shading.tif

the Swiss-style colour relief, the shading coloured by light and elevation (its options: colour --help):
  neural-hillshade colour dem.tif relief.tif

""" + options.EXIT_STATUS


def parser():
    return options.parser(PROG, DESCRIPTION, EPILOG, PARAMETERS)


class TerminalReport(Report):
    """Messages on stdout, warnings on stderr; progress as a bar on a terminal, else every tenth as a line."""

    def __init__(self, stream=sys.stdout):
        self.stream, self.bar = stream, stream.isatty()
        self.shown = None   # the fraction shown last, while a bar or a run of lines is under way

    def info(self, message):
        self.end_bar()
        print(message, file=self.stream, flush=True)

    def warning(self, message):
        self.end_bar()
        print(f"warning: {message}", file=sys.stderr, flush=True)

    def progress(self, fraction):
        if self.shown is not None and fraction < self.shown:   # a new stage starts from nothing
            self.end_bar()
        if self.bar:
            filled = int(fraction * BAR)
            self.stream.write(f"\r[{'#' * filled}{'.' * (BAR - filled)}] {fraction:4.0%}")
            self.stream.flush()
        elif self.shown is None or int(fraction * 10) > int(self.shown * 10):
            print(f"{int(fraction * 10) * 10}%", file=self.stream, flush=True)
        self.shown = fraction

    def end_bar(self):
        """End the line of a bar under way, so that what follows starts on a line of its own."""
        if self.bar and self.shown is not None:
            self.stream.write("\n")
        self.shown = None


def _options(args):
    values = {parameter.name: getattr(args, parameter.name) for parameter in PARAMETERS
              if parameter.option and parameter.shell}
    return ShadeOptions(**dict(values, water=_path(args.water), extent=tuple(args.extent) if args.extent else None))


def _path(name):
    """A path as every worker reads it: absolute where it is a file here, else as given (/vsicurl/...)."""
    return os.path.abspath(name) if name and os.path.exists(name) else name


def _model(args, report):
    """The model file: --model-file, --model, the shipped network for --map-scale, or the default."""
    return choose_model(shipped_models(), args.model, args.model_file and os.path.abspath(args.model_file),
                        args.map_scale, report)


def _run_folder(output):
    """A hidden folder beside OUTPUT for everything a run writes before OUTPUT itself."""
    if os.path.splitext(output)[1].lower() not in (".tif", ".tiff"):
        raise ShadingError(f"OUTPUT {output} must end in .tif: it is written as a Cloud-Optimized GeoTIFF.")
    if os.path.isdir(output):
        raise ShadingError(f"OUTPUT {output} is a folder; name the .tif file to write.")
    try:
        folder = tempfile.mkdtemp(prefix=f".{os.path.basename(output)}.", suffix=".partial",
                                  dir=os.path.dirname(output))
    except OSError as error:
        raise ShadingError(f"The folder of OUTPUT {output} does not exist or is not writable ({error.strerror}); "
                           "choose another OUTPUT.") from None
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(folder, 0o777 & ~umask)   # as a plain new folder: workers write their blocks into it
    return folder


def _remove(folder, tries=5):
    """Remove the run's folder; again while a cancelled task, still running on a worker, adds a file."""
    for _ in range(tries):
        shutil.rmtree(folder, ignore_errors=True)
        if not os.path.exists(folder):
            return
        time.sleep(0.2)


def shade_to_cog(args, report, colours=None, shading=None):
    """Plan, shade in this process or on the cluster, write the COG to OUTPUT; the run's folder goes away.
    With `colours` (a ColourTable), the colour relief in RGBA instead: of the grey `shading` where given
    (coloured in this process), else shaded and coloured block by block."""
    started = time.perf_counter()
    output = os.path.abspath(args.output)
    dem, model = _path(args.input), None if shading else _model(args, report)   # the same paths on every worker
    bands = 1 if colours is None else RGBA
    here, on_a_cluster = (bands * COG_HERE, COG), (bands * COG_ON_A_CLUSTER, COG)
    folder = _run_folder(output)
    try:
        if args.workers or args.scheduler:
            from .cluster import ClusterRun   # dask only where a cluster is asked for
            with ClusterRun(args.block_size, report, args.device, args.workers, args.scheduler) as run:
                plan = plan_run(dem, output, model, _options(args), report, folder, scan=run.scan,
                                made_of_shading=(on_a_cluster,))
                colouring = None if colours is None else Colouring(colours, plan.z_range)
                cog = (folder, on_a_cluster, plan.area.size)
                with _cog_space(*cog):   # the squares of the COG are tasks beside the blocks
                    blocks, made = run.shade_blocks(plan, folder, colouring)
            reference = mosaic(plan, blocks, os.path.join(folder, "blocks.vrt"), colouring and colouring.metadata)
            parts = [(block.shifted(-plan.area.row, -plan.area.col), path) for block, path in blocks]
            write = functools.partial(assemble, reference, parts, made)
        else:
            if shading:
                path = colour_dem(dem, output, colours, options=_options(args), shading=shading, report=report,
                                  folder=folder).path
            else:
                path = shade_dem(dem, output, model, _options(args), report, folder, made_of_shading=(here,),
                                 colours=colours).path
            cog, write = (folder, here, _cells(path)), functools.partial(write_here, path)
        report.info("Writing the Cloud-Optimized GeoTIFF (DEFLATE, with overviews), its tiles copied as "
                    "they were shaded.")
        writing = time.perf_counter()
        with _cog_space(*cog):
            write(output, folder, report.progress)
    finally:
        _remove(folder)
    report.info(f"Done in {time.perf_counter() - started:.1f} s, the Cloud-Optimized GeoTIFF in "
                f"{time.perf_counter() - writing:.1f} s: wrote {output}.")


def _cells(raster):
    dataset = gdal.Open(raster)
    return dataset.RasterXSize * dataset.RasterYSize


@contextlib.contextmanager
def _cog_space(folder, cog, cells):
    """The COG's files written into the run's folder, of `cells` cells shaded: where one fails for want of
    space, one line says so. A file of GDAL's that then fails to close is left to that line, not shown as
    Python's "Exception ignored" traceback."""
    per_cell, what = cog
    shown = sys.unraisablehook
    sys.unraisablehook = lambda unraisable: None if issubclass(unraisable.exc_type, RuntimeError) else shown(unraisable)
    try:
        with disk_space_checked(folder, per_cell * cells, what):
            yield
    finally:
        sys.unraisablehook = shown


def _one_line(error):
    return " ".join(str(error).split()) or type(error).__name__


def main(argv=None):
    argv = sys.argv[1:] if argv is None else [str(arg) for arg in argv]
    colour = argv[:1] == [colour_command.COLOUR]   # the subcommand, else the DEM
    given = colour_command.parser(PROG) if colour else parser()
    args = given.parse_args(argv[colour:])
    if args.block_size and not (args.workers or args.scheduler):
        given.error("--block-size splits the work over a cluster: give --workers or --scheduler too")
    if (args.water_layer or args.water_nodata) and not args.water:
        given.error("--water-layer and --water-nodata tell how to read and shade --water: give --water too")
    if colour:
        colour_command.check(args, given)
    signal.signal(signal.SIGTERM, signal.default_int_handler)   # a stopped run cleans up as after Ctrl-C
    report = TerminalReport()
    try:
        with naming(SHELL):   # the core's messages name the options as this command does
            shade_to_cog(args, report, *(colour_command.colour_relief(args) if colour else ()))
    except ShadingError as error:
        status, message = BAD_INPUT, f"error: {_one_line(error)}"
    except KeyboardInterrupt:
        status, message = CANCELLED, "cancelled: no output was written"
    except Exception as error:   # noqa: BLE001 (one clear line, never a traceback)
        status, message = FAILED, f"failed: {_one_line(error)}"
    else:
        return 0
    report.end_bar()
    print(f"{PROG}: {message}", file=sys.stderr)
    return status


if __name__ == "__main__":
    sys.exit(main())
