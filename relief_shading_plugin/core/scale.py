"""The cell size that a map scale asks for.

Rule (the parameter table's MAP_CELL_MM): cells of 0.1 mm on the map. It is the proportion of the
relief the shipped network learnt from (swisstopo's 1:100,000 relief, shaded on 10 m cells) and of
the 25 m network (the same relief generalised for about 1:250,000); at 0.1 mm a cell is about the
finest line a reader sees in a printed relief, so finer cells add work, not detail, and coarser
ones blur landforms the map still shows.
"""
from .errors import ShadingError
from .parameter_table import EXAMPLE_MAP, EXAMPLE_SCALE, MAP_CELL_MM, map_cell_m
from .parameters import named, parameter_named


def cell_size_for_scale(map_scale):
    """Metres on the ground of a MAP_CELL_MM cell on a map of scale 1:map_scale, at least MAP_SCALE's
    minimum."""
    smallest = parameter_named("map_scale").minimum
    if not map_scale >= smallest:
        raise ShadingError(f"{named('map_scale')} must be the scale's denominator, at least {smallest:g} (1:"
                           f"{smallest:,.0f}), e.g. {EXAMPLE_SCALE} for {EXAMPLE_MAP}, not {map_scale}.")
    return map_cell_m(map_scale)


def scale_for_cell_size(cell_m):
    """The map scale's denominator whose cells (cell_size_for_scale) are `cell_m` metres."""
    return cell_m * 1000.0 / MAP_CELL_MM


def cell_size_from_scale(map_scale, dem_cell_m):
    """(cell size in metres, the reason in words) for MAP_SCALE with CELL_SIZE left empty: the rule,
    but never finer than the DEM's own cells (finer cells add no terrain)."""
    wanted = cell_size_for_scale(map_scale)
    rule = (f"{named('map_scale')} 1:{map_scale:,.0f} asks for cells of {wanted:.4g} m ({MAP_CELL_MM:g} mm on the "
            "map, the proportion of the swisstopo relief the network learnt from: 1:100,000 on 10 m cells)")
    if wanted < dem_cell_m:
        return None, f"{rule}; the DEM's cells of {dem_cell_m:.4g} m are coarser, so it is shaded on its own cells."
    return wanted, f"{rule}: the DEM is resampled to them."
