"""Windows of a raster, in the manner of rasterio: a small value naming a block of cells."""
from dataclasses import dataclass


@dataclass(frozen=True)
class Window:
    row: int
    col: int
    height: int
    width: int

    @property
    def size(self):
        return self.height * self.width


def windows(height, width, size):
    """Square windows of `size` cells (smaller at the right and bottom edges), row by row."""
    return [Window(row, col, min(size, height - row), min(size, width - col))
            for row in range(0, height, size) for col in range(0, width, size)]
