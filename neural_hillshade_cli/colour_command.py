"""The subcommand `neural-hillshade colour DEM OUTPUT`: the Swiss-style colour relief of the algorithm
neuralhillshade:colour, with its parameters (core.colour_run_parameters): the DEM shaded and coloured in
one run, in this process or block by block on a cluster, or a grey shading given coloured in this process;
written as an RGBA Cloud-Optimized GeoTIFF as main.shade_to_cog writes the grey one."""
from relief_shading_plugin.core import colour_run_parameters, load_colour_table

from . import options

COLOUR = "colour"   # the subcommand's word, first on the command line

DESCRIPTION = """\
Draws a Swiss-style colour relief of an elevation model (DEM): the neural relief shading coloured by
the light and by elevation, as on the Swiss national maps and in Imhof's reliefs (Jenny and Hurni,
2006). A colour table gives each pair of grey and elevation its colour: in the shipped swiss table,
slopes in the light are warm and yellowish and those in shadow blue-violet, strongest on the highest
ground and more neutral towards the valleys. The DEM is shaded and coloured in one run, or --shading
colours a grey shading you have. OUTPUT is a Cloud-Optimized GeoTIFF in RGBA on the grid of the
shading, transparent where there is no data, with overviews: put it beneath your map's lines and
names in Normal blend mode."""

EPILOG = """\
examples:
  neural-hillshade colour dem.tif relief.tif
  neural-hillshade colour --cell-size 10 --colours hypsometric --water lakes.gpkg dem.tif relief.tif
  neural-hillshade colour --shading shading.tif --colours my_table.csv dem.tif relief.tif
  neural-hillshade colour --z-min 400 --z-max 4000 --workers 8 alps.vrt relief.tif

""" + options.EXIT_STATUS


def parser(prog):
    return options.parser(f"{prog} {COLOUR}", DESCRIPTION, EPILOG, colour_run_parameters())


def check(args, given):
    """Refuse options that do not go together, as `given` (the parser) refuses bad options."""
    if args.shading and (args.workers or args.scheduler):
        given.error("--shading is coloured in this process: leave out --workers and --scheduler, or leave out "
                    "--shading to shade and colour the DEM on the cluster")


def colour_relief(args):
    """(the colour table of --colours, read before any work, and the shading to colour or None)."""
    return load_colour_table(args.colours), args.shading
