"""Windows of a raster: a small value naming a block of cells, and the arithmetic on them (from
coordinates, shifted, cut into smaller windows, their grid)."""
import dataclasses
import math
from dataclasses import dataclass

from .errors import ShadingError
from .parameters import named


@dataclass(frozen=True)
class Window:
    """A block of cells: Window(row, col, height, width), the row and column of its top-left cell, then
    its size in rows and columns (rasterio's Window takes them in another order: col_off, row_off,
    width, height)."""
    row: int
    col: int
    height: int
    width: int

    @property
    def size(self):
        return self.height * self.width

    def shifted(self, rows, cols):
        """The same cells counted from another corner: `rows` and `cols` added."""
        return dataclasses.replace(self, row=self.row + rows, col=self.col + cols)


def windows(height, width, size):
    """Square windows of `size` cells (smaller at the right and bottom edges), row by row."""
    return [Window(row, col, min(size, height - row), min(size, width - col))
            for row in range(0, height, size) for col in range(0, width, size)]


def cut(area, size):
    """The windows of `size` cells a side of `area` (a Window), from its corner, row by row."""
    return [window.shifted(area.row, area.col) for window in windows(area.height, area.width, size)]


def window_grid(grid, window):
    """The grid (grid.Grid) of the cells of `window`."""
    return dataclasses.replace(grid, x0=grid.x0 + window.col * grid.cell_x, y0=grid.y0 - window.row * grid.cell_y,
                               width=window.width, height=window.height)


def _cell_edge(position, outwards):
    """The cell edge at `position` (in cells), rounded `outwards` (math.floor or math.ceil); a position
    within a millionth of a cell of an edge is that edge (an extent copied from a grid's corners carries
    the rounding of its arithmetic)."""
    nearest = round(position)
    return nearest if abs(position - nearest) < 1e-6 else outwards(position)


def from_bounds(extent, grid):
    """The Window of the grid's cells that meet `extent` (x_min, y_min, x_max, y_max, in the grid's
    CRS); the whole grid for None."""
    if extent is None:
        return Window(0, 0, grid.height, grid.width)
    x_min, y_min, x_max, y_max = extent
    if not (x_min < x_max and y_min < y_max):
        raise ShadingError(f"{named('extent')} {extent} is empty: give x min < x max and y min < y max, in the "
                           "DEM's CRS.")
    col0 = max(0, _cell_edge((x_min - grid.x0) / grid.cell_x, math.floor))
    col1 = min(grid.width, _cell_edge((x_max - grid.x0) / grid.cell_x, math.ceil))
    row0 = max(0, _cell_edge((grid.y0 - y_max) / grid.cell_y, math.floor))
    row1 = min(grid.height, _cell_edge((grid.y0 - y_min) / grid.cell_y, math.ceil))
    if col0 >= col1 or row0 >= row1:
        bounds = ", ".join(f"{b:.6g}" for b in grid.bounds)
        raise ShadingError(f"{named('extent')} {', '.join(f'{e:.6g}' for e in extent)} does not meet the DEM, "
                           f"which covers {bounds} (x min, y min, x max, y max in its CRS). Choose an extent on "
                           "the DEM.")
    return Window(row0, col0, row1 - row0, col1 - col0)
