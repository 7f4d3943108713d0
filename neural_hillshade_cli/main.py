"""The command `neural-hillshade DEM OUTPUT`: options, messages, exit status, and the run."""
import argparse
import contextlib
import functools
import os
import re
import shutil
import signal
import sys
import tempfile
import time

from osgeo import gdal

from relief_shading_plugin.core import (DEFAULT_MODEL, PARAMETERS, SHELL, Report, ShadeOptions, ShadingError,
                                        choose_model, disk_space_checked, naming, plan_run, shade_dem, shipped_models)

from .cog import assemble, mosaic, write_here

gdal.UseExceptions()

PROG = "neural-hillshade"
BAD_INPUT, FAILED, CANCELLED = 2, 1, 130
BAR = 40   # characters of the progress bar on a terminal
# what the COG takes beside the shading, in bytes a cell of it at most: the overviews the squares make
# (a third) and the COG (its tiles and overviews, 4/3); on a cluster also the squares' own tiles of the
# full resolution, where blocks do not start on the COG's tiles (1)
COG = "the Cloud-Optimized GeoTIFF with the files it is made of"
COG_HERE, COG_ON_A_CLUSTER = (1 / 3 + 4 / 3, COG), (1 / 3 + 4 / 3 + 1, COG)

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

exit status: 0 shaded, 1 failed, 2 bad input or options, 130 cancelled; a run that does not
finish leaves no OUTPUT."""

# the groups of the core's parameters in --help, and what heads them
GROUPS = {"shading": None, "tone": "  Adjust the network's shading to your map; each leaves it as it is by default.",
          "water": None, "advanced": None}


def _number(text, low=None, high=None, whole=False):
    try:
        value = int(text) if whole else float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a {'whole ' if whole else ''}number") from None
    if (low is not None and value < low) or (high is not None and value > high):
        span = f"from {low:g} to {high:g}" if high is not None else f"at least {low:g}"
        raise argparse.ArgumentTypeError(f"{text} is out of range: give {span}")
    return value


def _count(low):
    return lambda text: _number(text, low, whole=True)


def _between(low, high):
    return lambda text: _number(text, low, high)


def _address(text):
    if not re.fullmatch(r"\w+://.+:\d+", text):
        raise argparse.ArgumentTypeError(f"{text!r} is not a scheduler address such as tcp://10.0.0.1:8786")
    return text


class Parser(argparse.ArgumentParser):
    def error(self, message):
        """One line, and the exit status of bad input."""
        self.exit(BAD_INPUT, f"{self.prog}: error: {message}\n")


def _value_type(parameter):
    """What argparse makes of the option's text: a number in the parameter's range, or the text."""
    if parameter.kind in ("band", "integer"):
        return _count(parameter.minimum)
    if parameter.kind == "number" and parameter.minimum is not None:
        return _between(parameter.minimum, parameter.maximum)
    return _number if parameter.kind in ("number", "extent") else None


def _add(where, parameter, models):
    """The option (or positional argument) of a parameter of the core's table."""
    text = parameter.shell_help.format(default=parameter.default, models=", ".join(models),
                                       default_model=DEFAULT_MODEL)
    if parameter.group == "tone":
        text = f"{parameter.minimum:g} to {parameter.maximum:g}: {text}"
    if parameter.kind in ("raster", "destination"):
        return where.add_argument(parameter.name, metavar=parameter.metavar, help=text)
    if parameter.kind == "flag":
        return where.add_argument(parameter.flag, action="store_true", help=text)
    extra = {"choices": list(models) if parameter.kind == "model" else parameter.choices or None,
             "nargs": 4 if parameter.kind == "extent" else None, "type": _value_type(parameter)}
    return where.add_argument(parameter.flag, default=parameter.default, help=text,
                              metavar=None if parameter.kind == "choice" else parameter.metavar,
                              **{key: value for key, value in extra.items() if value is not None})


def parser():
    models = shipped_models()
    p = Parser(prog=PROG, description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    groups = {name: p.add_argument_group(name, heading) for name, heading in GROUPS.items()}
    which = groups["shading"].add_mutually_exclusive_group()   # a shipped model, or a file of one's own
    for parameter in PARAMETERS:
        if parameter.shell:
            where = p if parameter.kind in ("raster", "destination") else \
                which if parameter.kind in ("model", "file") else groups[parameter.group]
            _add(where, parameter, models)
    cluster = p.add_argument_group("beyond one machine", "  The DEM, the model and the folder of OUTPUT must be at the "
                                   "same paths on every worker\n  (a shared file system; the DEM may also be a GDAL "
                                   "network path).\n  The result is the same, cell for cell, as in one process.")
    where = cluster.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_count(1), metavar="N", help="shade on N processes of this computer, one "
                       "core each (a local Dask cluster)")
    where.add_argument("--scheduler", type=_address, metavar="tcp://HOST:PORT", help="shade on the workers of a "
                       "running Dask cluster (started with dask scheduler and dask worker)")
    cluster.add_argument("--block-size", type=_count(1), metavar="CELLS", help="cells per side of square blocks "
                         "for the workers to shade one at a time (default: blocks along the tile lattice, as few "
                         "and as large as keep every worker busy, so that few tiles at their edges are shaded "
                         "twice; sides on 256 cells let the COG take the blocks' tiles as they are)")
    return p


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
        raise ShadingError(f"OUTPUT {output} must end in .tif: the shading is written as a Cloud-Optimized GeoTIFF.")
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


def shade_to_cog(args, report):
    """Plan, shade in this process or on the cluster, write the COG to OUTPUT; the run's folder goes away."""
    started = time.perf_counter()
    output = os.path.abspath(args.output)
    dem, model = _path(args.input), _model(args, report)   # the same paths on every worker
    folder = _run_folder(output)
    try:
        if args.workers or args.scheduler:
            from .cluster import ClusterRun   # dask only where a cluster is asked for
            with ClusterRun(args.block_size, report, args.device, args.workers, args.scheduler) as run:
                plan = plan_run(dem, output, model, _options(args), report, folder, scan=run.scan,
                                made_of_shading=(COG_ON_A_CLUSTER,))
                cog = (folder, COG_ON_A_CLUSTER, plan.area.size)
                with _cog_space(*cog):   # the squares of the COG are tasks beside the blocks
                    blocks, made = run.shade_blocks(plan, folder)
            reference = mosaic(plan, blocks, os.path.join(folder, "blocks.vrt"))
            parts = [(block.shifted(-plan.area.row, -plan.area.col), path) for block, path in blocks]
            write = functools.partial(assemble, reference, parts, made)
        else:
            shading = shade_dem(dem, output, model, _options(args), report, folder, made_of_shading=(COG_HERE,)).path
            cog, write = (folder, COG_HERE, _cells(shading)), functools.partial(write_here, shading)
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
    options = parser()
    args = options.parse_args(argv)
    if args.block_size and not (args.workers or args.scheduler):
        options.error("--block-size splits the work over a cluster: give --workers or --scheduler too")
    if (args.water_layer or args.water_nodata) and not args.water:
        options.error("--water-layer and --water-nodata tell how to read and shade --water: give --water too")
    signal.signal(signal.SIGTERM, signal.default_int_handler)   # a stopped run cleans up as after Ctrl-C
    report = TerminalReport()
    try:
        with naming(SHELL):   # the core's messages name the options as this command does
            shade_to_cog(args, report)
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
