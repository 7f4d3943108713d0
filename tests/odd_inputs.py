"""Odd input that ended in a traceback, and the one sentence each now gets from every client: the core,
processing.run, qgis_process and the command line."""
import numpy as np

from rasters import cut_short, dem, tiled_copy, write_dem

# a DEM whose cells cannot be read from its first on: cut short, or gone during the run
MID_RUN = ("The DEM {dem} cannot be read from row 0, column 0 on: the file is damaged or incomplete, or its disk "
           "went away during the run; copy it again whole (or reconnect its disk) and shade again.")
# {dem} is the DEM's path, the parameters are named as the client names them (CELL_SIZE, --cell-size). The
# San Gabriel Mountains are 1197 x 643 cells of 30 m: 35.9 x 19.3 km, so that cells of 9645 m give the
# smallest shading, 4 x 2 cells.
SMALLEST = "too few for the network: its smallest shading of this DEM is 4 x 2 cells (at least 2 a side)"
ODD_INPUTS = {
    "one row": ({}, "The DEM {dem} has only 500 x 1 cells, too few to shade: a single row or column has no slope "
                    "across it; choose a DEM of at least 2 x 2 cells."),
    "one column": ({}, "The DEM {dem} has only 1 x 500 cells, too few to shade: a single row or column has no slope "
                       "across it; choose a DEM of at least 2 x 2 cells."),
    "cells of 100 km": ({"cell_size": 100000}, "{cell_size} 100000 m shades the DEM on only 1 x 1 cells, " + SMALLEST +
                        ", at {cell_size} 9645 m; choose at most that."),
    "600 times its cells": ({"cell_size": 18000}, "{cell_size} 18000 m shades the DEM on only 2 x 1 cells, " +
                            SMALLEST + ", at {cell_size} 9645 m; choose at most that."),
    "map of 1:1e9": ({"map_scale": 1000000000}, "{map_scale} 1:1,000,000,000 asks for cells of 100000 m, which shade "
                     "the DEM on only 1 x 1 cells, " + SMALLEST + ", at {map_scale} 1:96,450,000; choose at most that."),
    "cut short": ({}, MID_RUN),
}


def odd_input(case, folder):
    """(the DEM, the options as ShadeOptions' fields) of a case of ODD_INPUTS, made in `folder`."""
    options, _ = ODD_INPUTS[case]
    if case in ("one row", "one column"):
        ramp = np.linspace(100, 600, 500)[None, :]
        return write_dem(folder / "line.tif", ramp if case == "one row" else ramp.T), options
    if case == "cut short":
        return cut_short(tiled_copy(dem("san_gabriel_mountains_30m"), folder / "cut.tif")), options
    return dem("san_gabriel_mountains_30m"), options


def sentence(case, source, names):
    """The sentence of a case, its parameters named by names(field)."""
    return ODD_INPUTS[case][1].format(dem=source, cell_size=names("cell_size"), map_scale=names("map_scale"))
