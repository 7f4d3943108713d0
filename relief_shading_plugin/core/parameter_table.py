"""The table of parameters (Parameter, below), in the dialog's order: one entry for each, from which
the dialog, the command line and ShadeOptions come, and the rules that their help states, which the
core's checks read from here. A new parameter is an entry here and the code that acts on it."""
from dataclasses import dataclass
from typing import Optional

# the light every shipped network was trained with (upper left, the cartographic convention); the
# dialog shows it for an AZIMUTH left empty, which takes the light of the model itself
CARTOGRAPHIC_LIGHT = 315
WINDOW = 1024   # output cells per side of a window of the block loop
MAX_REFINEMENT = 4            # CELL_SIZE at most this many times finer than the DEM's cells
CELL_SIZE_WARNING_RATIO = 10  # shading cells beyond this many times the model's training cells are warned of
MAP_CELL_MM = 0.1             # MAP_SCALE's rule: cells of this side on the map, in mm (scale.py says why)


def map_cell_m(map_scale):
    """Metres on the ground of a cell of MAP_CELL_MM on a map of scale 1:map_scale."""
    return map_scale * MAP_CELL_MM / 1000.0


# the help's example: a map scale, as written, and the cells it asks for
EXAMPLE_SCALE = 250000
EXAMPLE_MAP, EXAMPLE_CELLS = f"1:{EXAMPLE_SCALE:,}", f"{map_cell_m(EXAMPLE_SCALE):g} m"


@dataclass(frozen=True)
class Parameter:
    name: str                    # the field of ShadeOptions (or of the run, where not `option`)
    kind: str                    # what it holds: see KINDS
    label: str = ""              # the dialog's label, short
    help: str = ""               # the dialog's explanation, one line, in a cartographer's words
    shell_help: str = ""         # the command line's, naming its options ({default}, {models} filled in)
    metavar: object = None       # the command line's word for the value
    minimum: Optional[float] = None
    maximum: Optional[float] = None
    default: object = None       # what the core does with the parameter left out (ShadeOptions' default)
    shown: Optional[float] = None   # what the dialog shows for it left out, which shades the same
    decimals: Optional[int] = None  # the digits the dialog shows after the point
    choices: tuple = ()
    group: str = "shading"       # the command line's group; "advanced" ones are folded away in the dialog
    option: bool = True          # a field of ShadeOptions; not: the DEM, the model, the output
    processing: bool = True      # a parameter of the Processing algorithm
    shell: bool = True           # an option of the command line

    @property
    def processing_name(self):
        return self.name.upper()

    @property
    def flag(self):
        return "--" + self.name.replace("_", "-")

    @property
    def python_type(self):
        return KINDS[self.kind] if self.default is not None else Optional[KINDS[self.kind]]


# the Python value that each kind of parameter holds in ShadeOptions
KINDS = {"raster": str, "band": int, "integer": int, "number": float, "model": str, "file": str, "polygons": str,
         "text": str, "flag": bool, "extent": tuple, "choice": str, "destination": str}


# Labels are short as in QGIS's own dialogs (with QGIS's " [optional]" at most 50 characters); each help
# is one line, as QGIS makes a paragraph of every line.
PARAMETERS = (
    Parameter('input', 'raster', option=False, metavar='DEM',
              label='Elevation layer',
              help=('The elevation model (DEM) to shade: any raster GDAL reads, in a projected or geographic CRS. '
                    'Holes (nodata) are filled for shading and stay empty in the result.'),
              shell_help=('the elevation model: any raster GDAL reads, projected, geographic or without CRS, holes '
                          'allowed; a file, or a GDAL network path such as /vsicurl/https://... or '
                          '/vsis3/bucket/dem.tif')),
    Parameter('band', 'band', minimum=1, default=1, metavar='N',
              label='Band number',
              help='The band of the elevation layer that holds the elevations.',
              shell_help='the band that holds the elevations (default: {default})'),
    Parameter('z_factor', 'number', minimum=0.001, maximum=1000, default=1.0, metavar='FACTOR',
              label='Z factor (metres per elevation unit)',
              help=('For an elevation model whose heights are not in metres and that does not say so: the metres '
                    'one of its units makes, 0.3048 for feet, 0.3048006 for US survey feet. A layer that names its '
                    'unit (the band\'s unit, such as ft or ftUS, or a vertical CRS in feet) is converted to metres '
                    'by itself: leave 1. Another value takes the place of the unit the layer names, so it also '
                    'corrects a wrong one. Z min and Z max are in metres either way, and the log says which unit '
                    'was used. It is no vertical exaggeration: the network sets its contrast from the heights in '
                    'metres; use Contrast for bolder relief.'),
              shell_help=('the metres one unit of the DEM\'s elevations makes, for a DEM that is not in metres and '
                          'does not say so: 0.3048 for feet, 0.3048006 for US survey feet. A DEM whose band unit or '
                          'vertical CRS names its unit is converted by itself (default: {default}); another value '
                          'takes the place of the unit it names')),
    Parameter('model', 'model', option=False, metavar='NAME',
              label='Shading model',
              help=("The network that shades. The shipped network learnt from swisstopo's hand-drawn 1:100,000 "
                    'relief; "analytic_lambert" is a plain Lambert shading, not a network.'),
              shell_help=('a shipped model: {models}. '
                          "The default, {default_model}, learnt from swisstopo's hand-drawn 1:100,000 "
                          "relief (with --map-scale: the network trained on the cells nearest that scale's); "
                          'analytic_lambert is a plain Lambert shading, not a network')),
    Parameter('model_file', 'file', option=False, metavar='FILE.onnx',
              label='Custom model file (.onnx)',
              help=('A model of your own instead of the shading model above, e.g. one trained with make train on '
                    'your own manual relief.'),
              shell_help='a model of your own instead, e.g. one trained with make train on your own manual relief'),
    Parameter('azimuth', 'number', minimum=0, maximum=360, shown=CARTOGRAPHIC_LIGHT, decimals=1, metavar='DEGREES',
              label='Azimuth of the light',
              help=(f'Where the light comes from, in degrees clockwise from north. {CARTOGRAPHIC_LIGHT} lights from '
                    'the upper left, '
                    'the cartographic convention and the light the shipped networks were trained with; left empty, '
                    'the light a model was trained with. The elevation model is turned, shaded and turned back, so '
                    'the network keeps its style for any direction; 135 lights from the lower right, which makes '
                    'relief look inverted to most readers.'),
              shell_help=('where the light comes from, clockwise from north (default: the light the model was '
                          f'trained with, {CARTOGRAPHIC_LIGHT}, the upper left of the map)')),
    Parameter('k_min', 'number', minimum=0, maximum=1, metavar='K',
              label='Lowest relative elevation K min (0-1)',
              help=('The network gives high terrain more contrast than low terrain, judging height on a scale from '
                    '0 to 1; K min and K max are where the lowest and the highest point of the elevation model lie '
                    'on it. Empty: chosen from the terrain, so that the network sees its slopes as steep as they '
                    "are. Metres become K at the rate of the network's training relief (for the shipped network "
                    'about 1,500 m for K 0 to 1 on 10 m cells), times the training cell size over yours, with the '
                    'relief exaggerated by the cube root of the cell ratio for coarser cells (x1.44 on 30 m cells, '
                    'x2.1 on 90 m); K starts at the elevation above sea level, lowered just enough for the highest '
                    'point to stay at 1. Lowlands thus shade softly, high mountains keep their craggy contrast, and '
                    'separate sheets of one elevation model match. The log says which range was chosen and why. Set '
                    'K min to start the range there instead (e.g. 0.3 for high terrain without lowland).'),
              shell_help=("where the lowest point lies on the network's scale of relative elevation, 0 to 1: the "
                          'network gives high terrain more contrast. Default: chosen from the terrain, so that '
                          'slopes look as steep as they are, lowlands soft and mountains craggy; alone, it starts '
                          'the chosen range there')),
    Parameter('k_max', 'number', minimum=0, maximum=1, metavar='K',
              label='Highest relative elevation K max (0-1)',
              help=('Where the highest point lies on the 0-1 scale of K min. Empty: chosen from the terrain, as K '
                    'min; given alone, the chosen range ends there. Set K min and K max both to take full control, '
                    'as in the paper: at K 0 to 0.2 the network treats the terrain as low, rounded country and '
                    'shades it with gentle transitions instead of craggy alpine contrast.'),
              shell_help=('where the highest point lies on that scale; --k-min 0 --k-max 0.2 shade rounded lowland '
                          'with gentle transitions (default: chosen from the terrain)')),
    Parameter('z_min', 'number', metavar='METRES',
              label='Elevation mapped to K min (Z min)',
              help=('Empty: the lowest elevation of the layer. Give both Z min and Z max, or neither. Shade '
                    'adjacent elevation models with the same Z min, Z max, K min and K max so that their tones '
                    'match.'),
              shell_help=("the elevation mapped to --k-min (default: the DEM's lowest); give --z-max too. Adjacent "
                          'sheets shaded with the same --z-min, --z-max, --k-min and --k-max match')),
    Parameter('z_max', 'number', metavar='METRES',
              label='Elevation mapped to K max (Z max)',
              help='Empty: the highest elevation of the layer.',
              shell_help="the elevation mapped to --k-max (default: the DEM's highest)"),
    Parameter('cell_size', 'number', metavar='METRES',
              label='Cell size (metres)',
              help=('Resamples the elevation model to cells of this size before shading; the result has these '
                    'cells. Coarser cells remove small landforms: the network then generalises as for a smaller map '
                    f"scale (e.g. {EXAMPLE_CELLS} for {EXAMPLE_MAP}, or give the map scale below). Empty: the "
                    "layer's own cells (geographic layers are resampled to cells square on the ground). At most "
                    f"{MAX_REFINEMENT} times finer than the layer's own cells (finer cells add no terrain, only "
                    f"work); stay within {CELL_SIZE_WARNING_RATIO} times the network's training cell size."),
              shell_help=('resample the DEM to cells of this size first: coarser cells generalise as for a smaller '
                          f"map scale (e.g. {EXAMPLE_CELLS} for {EXAMPLE_MAP}); at most {MAX_REFINEMENT} times "
                          "finer than the DEM's (default: the DEM's own cells, or those of --map-scale)")),
    Parameter('map_scale', 'number', minimum=1000, metavar='DENOMINATOR',
              label=f'Map scale (denominator, e.g. {EXAMPLE_SCALE})',
              help=(f'The scale of the map the shading is for, e.g. {EXAMPLE_SCALE} for {EXAMPLE_MAP}. With the '
                    f"cell size empty, it sets the cells to {MAP_CELL_MM:g} mm on the map ({EXAMPLE_CELLS} at "
                    f"{EXAMPLE_MAP}, never finer than the layer's own cells), so the network generalises for that "
                    'scale; the log says which cells it chose. From qgis_process or a script without MODEL, it also '
                    'picks the shipped network trained on the cells nearest that scale; a shading model chosen in '
                    'the dialog stays, and the log says when another shipped network fits the scale better.'),
              shell_help=(f'the scale of your map, e.g. {EXAMPLE_SCALE} for {EXAMPLE_MAP}: shades on cells of '
                          f"{MAP_CELL_MM:g} mm on the map ({EXAMPLE_CELLS} at {EXAMPLE_MAP}; never finer than the "
                          "DEM's, and --cell-size comes first), with the shipped network trained on the cells "
                          'nearest them (unless --model or --model-file)')),
    Parameter('aerial_perspective', 'number', minimum=-1, maximum=1, shown=0.0, decimals=2, metavar='AMOUNT',
              group='tone',
              label='Aerial perspective (-1 to 1)',
              help=('Contrast that changes with elevation, as distance softens a view from above: above 0 peaks and '
                    'ridges stay crisp while valleys recede into soft grey; below 0 the reverse, lowlands crisp and '
                    'summits faded. Empty or 0: as the network shades.'),
              shell_help=('contrast that rises with elevation, crisp peaks above hazy valleys as in Swiss '
                          'relief: at 1 twice the contrast on the highest ground and half on the lowest; below 0 '
                          'the reverse, soft summits above crisp lowlands (default: 0, none)')),
    Parameter('contrast', 'number', minimum=0.1, maximum=10, shown=1.0, decimals=2, metavar='FACTOR', group='tone',
              label='Contrast (0.1-10)',
              help=('Stretches the shading around the grey of flat land, so lakes and plains keep their tone while '
                    'slopes grow darker and lighter (above 1) or fade towards it (below 1). Empty or 1: unchanged.'),
              shell_help=('spread the tones away from the grey the network gives flat land, which stays '
                          'as it is: 1.5 gives bolder slopes, 0.7 a quieter relief under a busy map (default: 1, '
                          'unchanged)')),
    Parameter('brightness', 'number', minimum=-1, maximum=1, shown=0.0, decimals=2, metavar='AMOUNT', group='tone',
              label='Brightness (-1 to 1)',
              help=('Lightens (above 0) or darkens (below 0) the middle tones along a curve, keeping the darkest '
                    'shadows and pure white where they are. Empty or 0: unchanged.'),
              shell_help=('lighter (above 0) or darker middle tones, along a curve that keeps the darkest '
                          'shadows black and white white (default: 0, unchanged)')),
    Parameter('flat_detail', 'number', minimum=0, maximum=1, shown=0.0, decimals=2, metavar='AMOUNT', group='tone',
              label='Detail on flat land (0-1)',
              help=('Brings out small landforms of lowlands, terraces, dunes, levees and old river beds, which the '
                    'network smooths away: blends in that much of a plain analytic shading, on gentle slopes only, '
                    "fading out smoothly as slopes steepen, so mountains keep the network's generalised look. Empty "
                    'or 0: none.'),
              shell_help=("how much of an analytic shading's detail to bring into plains and gentle slopes "
                          '(full up to 2 degrees, none from 10), where the network smooths most: terraces, dykes, '
                          'river banks of a metre or two (default: 0, none)')),
    Parameter('water', 'polygons', metavar='FILE', group='water',
              label='Lakes and sea (polygons)',
              help=('Polygons of lakes and sea, in any CRS: their surface comes out as one even tone (the grey the '
                    "network gives flat land) instead of the ripples of the elevation model's noise, or "
                    'transparent, as chosen below. Any polygon layer (selected features only where ticked); from '
                    'the shell a file, with |layername=lakes for one layer of a GeoPackage.'),
              shell_help=('lakes and sea as polygons, in any vector file GDAL reads (GeoPackage, shapefile, '
                          'GeoJSON, ...) and any CRS: water shades as one even tone, without the ripples of the '
                          "DEM's water surface, and shores stay clean")),
    Parameter('water_layer', 'text', metavar='NAME', group='water', processing=False,
              shell_help='the layer of --water that holds the polygons (default: its first)'),
    Parameter('water_nodata', 'flag', default=False, group='water',
              label='Water as no data (transparent)',
              help=("Ticked (true): the water polygons come out as no data, so the map's own water colour shows "
                    'through the shading. Not ticked (false, the default): water comes out as one even tone.'),
              shell_help=('leave water as no data (0, transparent) instead of an even tone, for a map that colours '
                          'its water itself')),
    Parameter('extent', 'extent', metavar=('XMIN', 'YMIN', 'XMAX', 'YMAX'),
              label='Shade only this extent (preview)',
              help=('Shades only the cells of the elevation model inside this extent, in any CRS, to try the '
                    'settings on a small area first, in a fraction of the time: with the tones of the whole layer, '
                    'its cells come out as in a shading of the whole layer (to within a few grey levels near its '
                    'edges, where the network sees the terrain around the extent). The result covers just these '
                    'cells. Empty: the whole layer.'),
              shell_help=("shade only the cells of this rectangle, in the coordinates of the DEM's CRS (its units: "
                          'metres, degrees, ...): a quick preview of a large DEM, its cells as in the whole shading '
                          'to within a few grey levels; OUTPUT covers just that rectangle')),
    Parameter('blend', 'integer', minimum=0, default=20, metavar='CELLS', group='advanced',
              label='Tile blending width (cells)',
              help=('The network shades tile by tile; this is the width of the seam where neighbouring tiles '
                    'cross-fade, widened by up to 31 cells so that tiles lie whole 32-cell steps of the network '
                    'apart (28 cells for the default 20, with the shipped networks): then the network draws each '
                    'cell alike in whichever tile it falls.'),
              shell_help=('width of the seams where neighbouring tiles cross-fade, widened to whole 32-cell steps '
                          'of the network (default: {default}, 28 with the shipped networks)')),
    Parameter('tile_size', 'integer', minimum=32, metavar='CELLS', group='advanced',
              label='Tile size (cells)',
              help=('Input cells of each tile, a multiple of 32. Empty: large tiles of 768 to 1280 cells, the size '
                    "that wastes the fewest cells on this layer (fastest). The model's own size (256) reproduces "
                    'the tiling of the paper.'),
              shell_help=("input cells of each tile, a multiple of 32; 256 reproduces the paper's tiling (default: "
                          'large tiles, the size that wastes the fewest cells on this DEM)')),
    Parameter('precision', 'choice', choices=('auto', 'float', 'int8'), default='auto', group='advanced',
              label='Precision',
              help=("\"auto\" runs a model's int8 version (MODEL.int8.onnx beside it) where there is one and the "
                    'processor has int8 dot-product instructions; "float" always the full-precision model. The '
                    'shipped networks have no int8 version: quantised, they stray too far from the float shading.'),
              shell_help=("auto runs a model's int8 version where there is one and the processor is fast at it; "
                          'float always the full model (default: {default})')),
    Parameter('device', 'choice', choices=('auto', 'cpu', 'gpu'), default='auto', group='advanced',
              label='Device',
              help=('Where the network runs: "gpu" on the graphics card (NVIDIA with onnxruntime-gpu, DirectX 12 '
                    "with onnxruntime-directml, Apple's with Core ML; if this onnxruntime offers none, the run "
                    'stops and says which package brings one), "cpu" on the processor, "auto" on the graphics card '
                    'where onnxruntime offers one, else on the processor.'),
              shell_help=("where the network runs: auto on a GPU where onnxruntime has one (NVIDIA's CUDA with "
                          'onnxruntime-gpu, DirectML, Core ML), else on the processor; gpu insists on the GPU and '
                          "stops when there is none; cpu always on the processor; on a cluster, each worker's "
                          '(default: {default})')),
    Parameter('output', 'destination', option=False, metavar='OUTPUT',
              label='Neural hillshade',
              help=('An 8-bit GeoTIFF on the grid and in the CRS of the elevation model: 1 darkest, 255 white, 0 no '
                    'data. It opens grey and transparent where there is no data, in Multiply blend mode: put it '
                    'above your map layers.'),
              shell_help='the shading to write, a .tif file (never the DEM itself)'),
    Parameter("window", "integer", default=WINDOW, processing=False, shell=False),
)
