"""The command `neural-hillshade DEM OUTPUT`: options, messages, exit status, and the run."""
import argparse
import os
import re
import shutil
import signal
import sys
import tempfile
import time

from relief_shading_plugin.core import Report, ShadeOptions, ShadingError
from relief_shading_plugin.core.model import DEFAULT_MODEL, DEVICES, PRECISIONS, model_for_map_scale, shipped_models
from relief_shading_plugin.core.raster_io import gdal_exceptions
# a preview in one process reads and fills only the cells it needs, as shade_dem does
from relief_shading_plugin.core.shade import plan_here, plan_shading, write_shading
from relief_shading_plugin.core.tone import LIMITS as TONE_LIMITS

from .cog import mosaic, write_cog

PROG = "neural-hillshade"
BAD_INPUT, FAILED, CANCELLED = 2, 1, 130
BAR = 40   # characters of the progress bar on a terminal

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

TONE_HELP = {   # the core's tone controls (tone.LIMITS), in a map maker's words
    "aerial_perspective": ("AMOUNT", "contrast that rises with elevation, crisp peaks above hazy valleys as in "
                           "Swiss relief: at 1 twice the contrast on the highest ground and half on the lowest; "
                           "below 0 the reverse, soft summits above crisp lowlands (default: 0, none)"),
    "contrast": ("FACTOR", "spread the tones away from the grey the network gives flat land, which stays as it "
                 "is: 1.5 gives bolder slopes, 0.7 a quieter relief under a busy map (default: 1, unchanged)"),
    "brightness": ("AMOUNT", "lighter (above 0) or darker middle tones, along a curve that keeps the darkest "
                   "shadows black and white white (default: 0, unchanged)"),
    "flat_detail": ("AMOUNT", "how much of an analytic shading's detail to bring into plains and gentle slopes "
                    "(full up to 2 degrees, none from 10), where the network smooths most: terraces, dykes, "
                    "river banks of a metre or two (default: 0, none)"),
}

# the core names the options as the Processing algorithm does; its messages name them as here
OPTION_NAMES = {"K_MIN": "--k-min", "K_MAX": "--k-max", "Z_MIN": "--z-min", "Z_MAX": "--z-max",
                "CELL_SIZE": "--cell-size", "BLEND": "--blend", "MODEL": "--model", "MAP_SCALE": "--map-scale",
                "EXTENT": "--extent", "DEVICE": "--device", "WATER": "--water", "WATER_LAYER": "--water-layer",
                "WATER_NODATA": "--water-nodata",
                **{name.upper(): f"--{name.replace('_', '-')}" for name in TONE_LIMITS}}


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


def parser():
    models = shipped_models()
    p = Parser(prog=PROG, description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dem", metavar="DEM", help="the elevation model: any raster GDAL reads, projected, geographic or "
                   "without CRS, holes allowed; a file, or a GDAL network path such as /vsicurl/https://... or "
                   "/vsis3/bucket/dem.tif")
    p.add_argument("output", metavar="OUTPUT", help="the shading to write, a .tif file (never the DEM itself)")
    shading = p.add_argument_group("shading")
    shading.add_argument("--band", type=_count(1), default=1, metavar="N", help="the band that holds the elevations "
                         "(default: 1)")
    which = shading.add_mutually_exclusive_group()
    which.add_argument("--model", choices=list(models), metavar="NAME", help=f"a shipped model: "
                       f"{', '.join(models)}. The default, {DEFAULT_MODEL}, learnt from swisstopo's hand-drawn "
                       "1:100,000 relief (with --map-scale: the network trained on the cells nearest that "
                       "scale's); analytic_lambert is a plain Lambert shading, not a network")
    which.add_argument("--model-file", metavar="FILE.onnx", help="a model of your own instead, e.g. one trained "
                       "with make train on your own manual relief")
    shading.add_argument("--azimuth", type=_between(0, 360), metavar="DEGREES",
                         help="where the light comes from, clockwise from north (default: the light the model was "
                         "trained with, 315, the upper left of the map)")
    shading.add_argument("--k-min", type=_between(0, 1), metavar="K", help="where the lowest "
                         "point lies on the network's scale of relative elevation, 0 to 1: the network gives high "
                         "terrain more contrast. Default: chosen from the terrain, so that slopes look as steep "
                         "as they are, lowlands soft and mountains craggy; alone, it starts the chosen range there")
    shading.add_argument("--k-max", type=_between(0, 1), metavar="K", help="where the highest "
                         "point lies on that scale; --k-min 0 --k-max 0.2 shade rounded lowland with gentle "
                         "transitions (default: chosen from the terrain)")
    shading.add_argument("--z-min", type=_number, metavar="METRES", help="the elevation mapped to --k-min "
                         "(default: the DEM's lowest); give --z-max too. Adjacent sheets shaded with the same "
                         "--z-min, --z-max, --k-min and --k-max match")
    shading.add_argument("--z-max", type=_number, metavar="METRES", help="the elevation mapped to --k-max "
                         "(default: the DEM's highest)")
    shading.add_argument("--cell-size", type=_number, metavar="METRES", help="resample the DEM to cells of this "
                         "size first: coarser cells generalise as for a smaller map scale (e.g. 25 m for "
                         "1:250,000); at most 4 times finer than the DEM's (default: the DEM's own cells, or "
                         "those of --map-scale)")
    shading.add_argument("--map-scale", type=_between(1, None), metavar="DENOMINATOR", help="the scale of your "
                         "map, e.g. 250000 for 1:250,000: shades on cells of 0.1 mm on the map (25 m at "
                         "1:250,000; never finer than the DEM's, and --cell-size comes first), with the shipped "
                         "network trained on the cells nearest them (unless --model or --model-file)")
    shading.add_argument("--extent", type=_number, nargs=4, metavar=("XMIN", "YMIN", "XMAX", "YMAX"),
                         help="shade only the cells of this rectangle, in the coordinates of the DEM's CRS (its "
                         "units: metres, degrees, ...): a quick preview of a large DEM whose cells are exactly "
                         "those of the whole shading there; OUTPUT covers just that rectangle")
    tone = p.add_argument_group("tone", "  Adjust the network's shading to your map; each leaves it as it is by "
                                "default.")
    for name, (low, high) in TONE_LIMITS.items():
        metavar, text = TONE_HELP[name]
        tone.add_argument(f"--{name.replace('_', '-')}", type=_between(low, high), metavar=metavar,
                          help=f"{low:g} to {high:g}: {text}")
    water = p.add_argument_group("water")
    water.add_argument("--water", metavar="FILE", help="lakes and sea as polygons, in any vector file GDAL reads "
                       "(GeoPackage, shapefile, GeoJSON, ...) and any CRS: water shades as one even tone, without "
                       "the ripples of the DEM's water surface, and shores stay clean")
    water.add_argument("--water-layer", metavar="NAME", help="the layer of --water that holds the polygons "
                       "(default: its first)")
    water.add_argument("--water-nodata", action="store_true", help="leave water as no data (0, transparent) "
                       "instead of an even tone, for a map that colours its water itself")
    advanced = p.add_argument_group("advanced")
    advanced.add_argument("--blend", type=_count(0), default=ShadeOptions.blend, metavar="CELLS",
                          help="width of the seams where neighbouring tiles cross-fade (default: "
                          f"{ShadeOptions.blend})")
    advanced.add_argument("--tile-size", type=_count(32), metavar="CELLS", help="input cells of each tile, a "
                          "multiple of 32; 256 reproduces the paper's tiling (default: large tiles, the size that "
                          "wastes the fewest cells on this DEM)")
    advanced.add_argument("--precision", choices=PRECISIONS, default="auto", help="auto runs a model's int8 "
                          "version where there is one and the processor is fast at it; float always the full "
                          "model (default: auto)")
    advanced.add_argument("--device", choices=DEVICES, default="auto", help="where the network runs: auto on a "
                          "GPU where onnxruntime has one (NVIDIA's CUDA with onnxruntime-gpu, DirectML, Core ML), "
                          "else on the processor; gpu insists on the GPU and stops when there is none; cpu always "
                          "on the processor; on a cluster, each worker's (default: auto)")
    cluster = p.add_argument_group("beyond one machine", "  The DEM, the model and the folder of OUTPUT must be at the "
                                   "same paths on every worker\n  (a shared file system; the DEM may also be a GDAL "
                                   "network path).\n  The result is the same, cell for cell, as in one process.")
    where = cluster.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_count(1), metavar="N", help="shade on N processes of this computer, one "
                       "core each (a local Dask cluster)")
    where.add_argument("--scheduler", type=_address, metavar="tcp://HOST:PORT", help="shade on the workers of a "
                       "running Dask cluster (started with dask scheduler and dask worker)")
    cluster.add_argument("--block-size", type=_count(1), metavar="CELLS", help="cells per side of the blocks "
                         "that the workers shade one at a time; larger blocks waste less at their edges, smaller "
                         "ones spread better over the workers (default: up to 16384, at least three blocks per "
                         "worker)")
    return p


class TerminalReport(Report):
    """Messages on stdout, warnings on stderr; progress as a bar on a terminal, else every tenth as a line."""

    def __init__(self, stream=sys.stdout):
        self.stream, self.bar = stream, stream.isatty()
        self.shown = None   # the fraction shown last, while a bar or a run of lines is under way

    def info(self, message):
        self.end_bar()
        print(_as_options(message), file=self.stream, flush=True)

    def warning(self, message):
        self.end_bar()
        print(f"warning: {_as_options(message)}", file=sys.stderr, flush=True)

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
    return ShadeOptions(band=args.band, azimuth=args.azimuth, k_min=args.k_min, k_max=args.k_max, z_min=args.z_min,
                        z_max=args.z_max, cell_size=args.cell_size, blend=args.blend, tile_size=args.tile_size,
                        precision=args.precision, aerial_perspective=args.aerial_perspective,
                        contrast=args.contrast, brightness=args.brightness, flat_detail=args.flat_detail,
                        water=_path(args.water), water_layer=args.water_layer, water_nodata=args.water_nodata,
                        extent=tuple(args.extent) if args.extent else None, map_scale=args.map_scale,
                        device=args.device)


def _path(name):
    """A path as every worker reads it: absolute where it is a file here, else as given (/vsicurl/...)."""
    return os.path.abspath(name) if name and os.path.exists(name) else name


def _model(args):
    """The model file: --model-file, --model, the shipped network for --map-scale, or the default."""
    if args.model_file:
        return os.path.abspath(args.model_file)
    models = shipped_models()
    if args.model:
        return models[args.model]
    if args.map_scale and models:
        return model_for_map_scale(models, args.map_scale)
    if DEFAULT_MODEL not in models:
        raise ShadingError("No model is installed in the models folder; give --model-file.")
    return models[DEFAULT_MODEL]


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


def shade(args, report):
    """Plan, shade in this process or on the cluster, write the COG to OUTPUT; the run's folder goes away."""
    started = time.perf_counter()
    output = os.path.abspath(args.output)
    dem, model = _path(args.dem), _model(args)   # the same paths on every worker
    folder = _run_folder(output)
    try:
        with gdal_exceptions():
            if args.workers or args.scheduler:
                from .cluster import ClusterRun   # dask only where a cluster is asked for
                with ClusterRun(args.block_size, report, args.device, args.workers, args.scheduler) as run:
                    plan, _, _ = plan_shading(dem, output, model, _options(args), report, folder, scan=run.scan)
                    source = mosaic(plan, run.shade(plan, folder), os.path.join(folder, "blocks.vrt"))
            else:
                plan, network, elevations = plan_here(dem, output, model, _options(args), report, folder)
                source, tiles = write_shading(plan, network, elevations, plan.all_windows,
                                              os.path.join(folder, "shading.tif"), plan.area, report)
                report.info(f"Shaded {tiles} tiles in {time.perf_counter() - started:.1f} s.")
            report.info("Writing the Cloud-Optimized GeoTIFF (DEFLATE, with overviews).")
            writing = time.perf_counter()
            write_cog(source, output, os.path.join(folder, "cog.tif"), report.progress)
    finally:
        _remove(folder)
    report.info(f"Done in {time.perf_counter() - started:.1f} s, the Cloud-Optimized GeoTIFF in "
                f"{time.perf_counter() - writing:.1f} s: wrote {output}.")


def _as_options(text):
    """A message of the core with the algorithm's parameter names written as this command's options."""
    for name, option in OPTION_NAMES.items():
        text = re.sub(rf"\b{name}\b", option, text)
    return text


def _one_line(error):
    return _as_options(" ".join(str(error).split()) or type(error).__name__)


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
        shade(args, report)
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
