"""Colour tables of the colour relief, after Jenny and Hurni (2006), "Swiss-style colour relief shading
modulated by elevation and by exposure to illumination", The Cartographic Journal 43(3): a colour for
every pair of the shading's grey (0 darkest to 1 white, across) and relative elevation (0 lowest to 1
highest, up), read from an image drawn as the paper draws it or from colour reference points; and a
run's look-up table, made once, which gives a colour to every grey level and step of elevation.
"""
import csv
import functools
import os
from dataclasses import dataclass
from typing import Optional

import numpy as np
from osgeo import gdal

from .errors import ShadingError
from .parameters import named

SHIPPED = os.path.join(os.path.dirname(os.path.abspath(__file__)), "colours")
TABLE_CELLS = 129        # a side of the table that scattered reference points fill
IDW_POWER = 2            # inverse-distance weighting: weights fall with the square of the distance
ELEVATION_STEPS = 1024   # of the look-up table: a step is under a thousandth of the range
GREY_LEVELS = 256        # the shading's bytes: 0 no data, 1 darkest (grey 0) to 255 white (grey 1)
TABLES_KEPT = 8          # tables a process keeps, the last read
HEADER = ["grey", "elevation", "red", "green", "blue"]
ROW_RULE = ("each row is grey, elevation, red, green, blue: grey and elevation from 0 to 1, colours from 0 to 255 "
            "(or water, red, green, blue)")


@dataclass(frozen=True, eq=False)
class ColourTable:
    """Colours on a grid of the plane of grey and relative elevation, interpolated bilinearly between
    its nodes (held beyond the outer ones). Plain values, which travel to other processes."""
    name: str
    greys: np.ndarray        # the columns' greys, rising
    elevations: np.ndarray   # the rows' relative elevations, rising: row 0 is the lowest
    colours: np.ndarray      # (rows, columns, 3): red, green, blue from 0 to 255
    water: Optional[tuple] = None   # lakes and sea; None: water takes the table's colour of its even tone

    def lookup(self, steps=ELEVATION_STEPS):
        """RGBA bytes of each (step of elevation, grey level): steps x 256 x 4, level 0 (no data) clear."""
        greys = np.arange(GREY_LEVELS - 1) / (GREY_LEVELS - 2)
        cells = _linear(self.elevations, np.linspace(0, 1, steps), _linear(self.greys, greys, self.colours, 1), 0)
        table = np.zeros((steps, GREY_LEVELS, 4), np.uint8)
        table[:, 1:, :3] = np.rint(np.clip(cells, 0, 255))
        table[:, 1:, 3] = 255
        return table


def _linear(nodes, at, values, axis):
    """`values` (nodes along `axis`) interpolated linearly at the positions `at`, held beyond the ends."""
    if len(nodes) == 1:
        return np.repeat(values, len(at), axis)
    lower = np.clip(np.searchsorted(nodes, at, side="right") - 1, 0, len(nodes) - 2)
    weight = np.clip((at - nodes[lower]) / (nodes[lower + 1] - nodes[lower]), 0, 1)
    shape = [1] * values.ndim
    shape[axis] = len(at)
    weight = weight.reshape(shape)
    return np.take(values, lower, axis) * (1 - weight) + np.take(values, lower + 1, axis) * weight


def shipped_colour_tables():
    """{name: file} of the tables that come with the plugin."""
    return {os.path.splitext(name)[0]: os.path.join(SHIPPED, name) for name in sorted(os.listdir(SHIPPED))
            if name.endswith(".csv")}


def read_colour_table(colours):
    """The ColourTable of `colours`: a shipped table's name, a PNG (or any image GDAL reads) or a CSV of
    reference points; a table that cannot be read is said in one sentence."""
    shipped = shipped_colour_tables()
    path = shipped.get(colours, colours)
    if not os.path.isfile(path):
        raise ShadingError(f"{named('colours')} {colours} is neither a shipped colour table ({', '.join(shipped)}) "
                           "nor a file: give one of those names, or a PNG or CSV file of your own.")
    version = os.stat(path)
    return _read_file(path, os.path.abspath(path), version.st_mtime_ns, version.st_size)


@functools.lru_cache(maxsize=TABLES_KEPT)
def _read_file(path, *version):
    """The table of the file at `path`, read once per `version` (where it is, its time and size): the runs
    after (the live view's views) take the same table, and so its look-up table as made (colour.py)."""
    name = os.path.splitext(os.path.basename(path))[0]
    if path.lower().endswith(".csv"):
        return from_reference_points(name, *_reference_points(path))
    return ColourTable(name, *_image(path))


def _image(path):
    """(greys, elevations, colours) of a table drawn as an image: grey across (dark at the left),
    elevation down the image (high at the top), each pixel a node."""
    try:
        dataset = gdal.Open(str(path))
    except RuntimeError:
        dataset = None
    if dataset is None:
        raise ShadingError(f"{named('colours')} {path} cannot be read as an image: give a PNG with grey across "
                           "(dark at the left) and elevation down (high at the top), or a CSV of reference points.")
    band = dataset.GetRasterBand(1)
    if band.DataType != gdal.GDT_Byte:
        raise ShadingError(f"{named('colours')} {path} holds {gdal.GetDataTypeName(band.DataType)} values: save "
                           "it as an 8-bit RGB image (0 to 255 a colour).")
    if band.GetColorTable() is not None:   # a palette image: its pixels are indices into the palette
        palette = band.GetColorTable()
        entries = np.array([palette.GetColorEntry(i)[:3] for i in range(palette.GetCount())], float)
        colours = entries[np.minimum(band.ReadAsArray(), len(entries) - 1)]
    else:
        planes = dataset.ReadAsArray().astype(float)
        planes = planes[None] if planes.ndim == 2 else planes
        colours = np.moveaxis(planes[[0, 1, 2]] if len(planes) >= 3 else planes[[0, 0, 0]], 0, -1)
    rows, columns = colours.shape[:2]
    return np.linspace(0, 1, columns), np.linspace(0, 1, rows), colours[::-1]


def _numbers(fields, path, number, limits):
    try:
        values = [float(field) for field in fields]
    except ValueError:
        values = None
    if values is None or len(values) != len(limits) or not all(0 <= v <= top for v, top in zip(values, limits)):
        raise ShadingError(f"Line {number} of {named('colours')} {path} does not parse ({', '.join(fields)}): "
                           f"{ROW_RULE}.")
    return values


def _reference_points(path):
    """(points, water) of a CSV: points as [grey, elevation, red, green, blue], water (red, green, blue)
    or None. Lines may hold a header and comments after #."""
    points, water = [], None
    try:
        with open(path, newline="", encoding="utf-8-sig") as table:
            lines = list(table)
    except (UnicodeDecodeError, OSError) as error:
        raise ShadingError(f"{named('colours')} {path} cannot be read as a CSV text file ({error}): give a CSV of "
                           "reference points, or a PNG.") from None
    for number, fields in enumerate(csv.reader(line.split("#", 1)[0] for line in lines), 1):
        fields = [field.strip() for field in fields]
        if not any(fields) or [field.lower() for field in fields] == HEADER:
            continue
        if fields[0].lower() == "water":
            water = tuple(int(round(v)) for v in _numbers(fields[1:], path, number, (255,) * 3))
        else:
            points.append(_numbers(fields, path, number, (1, 1, 255, 255, 255)))
    if len({(grey, elevation) for grey, elevation, *_ in points}) < len(points):
        raise ShadingError(f"{named('colours')} {path} has two reference points at one grey and elevation: give "
                           "each pair one colour.")
    if len(points) < 2:
        raise ShadingError(f"{named('colours')} {path} has {len(points)} reference point{'s' * (len(points) != 1)}; "
                           f"a table needs at least two: {ROW_RULE}.")
    return np.array(points), water


def from_reference_points(name, points, water=None):
    """The table of reference points [grey, elevation, red, green, blue], at most one at each pair of
    grey and elevation: where they lie on a full grid (every grey of them at every elevation of them),
    that grid, interpolated bilinearly; otherwise each cell of a TABLE_CELLS grid takes the mean of the
    points weighted by inverse distance (Jenny and Hurni)."""
    greys, elevations = np.unique(points[:, 0]), np.unique(points[:, 1])
    if len(points) == len(greys) * len(elevations):   # no pair twice, so each pair of the grid once
        colours = np.empty((len(elevations), len(greys), 3))
        colours[np.searchsorted(elevations, points[:, 1]), np.searchsorted(greys, points[:, 0])] = points[:, 2:]
        return ColourTable(name, greys, elevations, colours, water)
    nodes = np.linspace(0, 1, TABLE_CELLS)
    grey, elevation = np.meshgrid(nodes, nodes)
    squared = (grey[..., None] - points[:, 0]) ** 2 + (elevation[..., None] - points[:, 1]) ** 2
    on_point = squared == 0
    weights = np.where(on_point.any(-1, keepdims=True), on_point,
                       1 / np.maximum(squared, 1e-300) ** (IDW_POWER / 2))
    colours = weights @ points[:, 2:] / weights.sum(-1, keepdims=True)
    return ColourTable(name, nodes, nodes, colours, water)
