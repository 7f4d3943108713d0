"""The parameters of a colour relief run: those of a shading run (parameter_table.PARAMETERS), which
shade the DEM where no shading is given, with the shading and the colour table after the DEM, and the
elevation range and the output worded for colours. Each is defined here once, for every adapter."""
import dataclasses

from .parameter_table import PARAMETERS, Parameter

SHADING = Parameter(
    'shading', 'shading', option=False, metavar='SHADING.tif', group='colour',
    label='Grey shading to colour (optional)',
    help=('A grey relief shading of the elevation layer, such as the result of Neural hillshade (1 darkest to 255 '
          'white, 0 no data), in any CRS: its cells are coloured, and the result lies on its grid. Empty: the '
          'network shades the elevation layer first, with the settings below, in the same run. With a shading '
          'given, of the settings below only the band, the elevation unit, Z min and Z max and the water count.'),
    shell_help=('a grey shading of the DEM to colour, such as the output of neural-hillshade (default: the DEM is '
                'shaded first with the options below, in the same run)'))
COLOURS = Parameter(
    'colours', 'colours', option=False, default='swiss', metavar='NAME|FILE', group='colour',
    label='Colour table',
    help=('The colour of every pair of light and elevation, as in Jenny and Hurni (2006): "swiss" after the Swiss '
          "national maps and Imhof's reliefs, warm yellowish lights and blue-violet shadows, strongest on the "
          'highest ground and more neutral towards the valleys, which take a medium tone; "hypsometric" classic '
          'tints, green lowlands to light high ground, the shading multiplied in; "grey" the grey shading itself. '
          'Or a file of your own: a PNG with the grey of the shading across (dark at the left) and elevation down '
          '(high at the top), or a CSV of colour reference points, a line "grey, elevation, red, green, blue" '
          'each (grey and elevation from 0 to 1, colours from 0 to 255; "water, red, green, blue" colours lakes '
          'and sea), which fill the table by inverse-distance weighting.'),
    shell_help=('the colour table: swiss (warm lights, blue-violet shadows, strongest on high ground), '
                'hypsometric (green lowlands to light high ground, shaded) or grey (the shading itself), or a PNG '
                '(grey across, dark at the left; elevation down, high at the top) or a CSV of reference points '
                '(grey, elevation, red, green, blue) of your own (default: {default})'))
COLOUR_PARAMETERS = (SHADING, COLOURS)

# the entries of the shading run's table that mean more in a colour relief run
WORDING = {
    'z_min': dict(
        label='Elevation at the colours\' bottom (Z min)',
        help=('The elevation at the bottom of the colour table, and the one mapped to K min where the network '
              'shades: lower ground takes the bottom\'s colours. Empty: the lowest elevation of the layer. Give both '
              'Z min and Z max, or neither; colour adjacent elevation models with the same values so that their '
              'colours and tones match.'),
        shell_help=("the elevation at the bottom of the colour table, and mapped to --k-min where the DEM is shaded "
                    "(default: the DEM's lowest); give --z-max too")),
    'z_max': dict(
        label='Elevation at the colours\' top (Z max)',
        help=('The elevation at the top of the colour table, and the one mapped to K max where the network shades: '
              'higher ground takes the top\'s colours. Empty: the highest elevation of the layer.'),
        shell_help="the elevation at the top of the colour table, and mapped to --k-max (default: the DEM's highest)"),
    'output': dict(
        label='Colour relief',
        help=('An 8-bit RGBA GeoTIFF on the grid and in the CRS of the shading: red, green, blue, and alpha '
              'transparent where there is no data. It opens as a colour image in Normal blend mode, a finished '
              'relief to put beneath the lines and names of a map.'),
        shell_help='the colour relief to write, a .tif file (never the DEM itself)'),
}


def colour_run_parameters():
    """The parameters of a colour relief run, in the dialog's order: the DEM, the shading and the colour
    table, then those of the shading run, worded for colours where WORDING says."""
    worded = [dataclasses.replace(p, **WORDING[p.name]) if p.name in WORDING else p for p in PARAMETERS]
    return [worded[0], *COLOUR_PARAMETERS, *worded[1:]]
