"""An area cut into blocks along the tile lattice, for processes that shade one block each.

A lattice tile that two blocks need is shaded by both: tiles overlap by their blend, so a seam between
two blocks always costs at least the row (or column) of tiles it runs through, and one more where it
runs through the overlap of two tiles. So seams run where they cross the fewest tiles, on the
output's tiles (ALIGN cells, so that each block's tiles are the output's), and the count and shape of
the blocks are those that keep the workers busy the shortest time, in tiles shaded.
"""
import dataclasses
import math

from .windows import Window

ALIGN = 256          # cells: seams lie on the output's tiles
LARGEST_WIDTH = 32768   # cells across a block: a block keeps a row of tiles as wide as itself in memory
MORE_BLOCKS = 3      # blocks per worker tried beyond one


def block_tiles(plan, block):
    """The lattice tiles (ty, tx) that shading `block` (a Window of the plan's grid) needs."""
    whole = dataclasses.replace(plan, window=max(block.height, block.width))
    return {tile for _, _, needed in whole.windows_of(block) for tile in needed}


def _seam(plan, axis, ideal, low, high):
    """The grid line near `ideal` (rows for axis 0, columns for 1), on ALIGN cells from `low` and strictly
    between `low` and `high`, whose two sides share the fewest tiles; None where there is none."""
    tiles = plan.tiles if axis == 0 else plan.tiles.across
    area, step, reach = plan.area, tiles.step, tiles.output_size
    first = low + max(1, math.ceil((ideal - step - low) / ALIGN)) * ALIGN
    candidates = range(first, min(high, ideal + step + 1), ALIGN)
    best = None
    for line in candidates:
        before, after = min(reach, line - low), min(reach, high - line)
        if axis == 0:
            sides = Window(line - before, area.col, before, area.width), Window(line, area.col, after, area.width)
        else:
            sides = Window(area.row, line - before, area.height, before), Window(area.row, line, area.height, after)
        score = (len(block_tiles(plan, sides[0]) & block_tiles(plan, sides[1])), abs(line - ideal))
        best = min(best, (score, line)) if best else (score, line)
    return best and best[1]


def _seams(plan, axis, count):
    """count - 1 seams cutting the area into `count` parts along an axis (fewer where it is too small)."""
    start, length = (plan.area.row, plan.area.height) if axis == 0 else (plan.area.col, plan.area.width)
    lines, low = [start], start
    for index in range(1, count):
        line = _seam(plan, axis, start + round(length * index / count), low, start + length)
        if line is not None and line > low:
            lines.append(line)
            low = line
    return lines + [start + length]


def _makespan(works, workers):
    """The longest total work of a worker, blocks given largest first to the least busy worker."""
    loads = [0] * workers
    for work in sorted(works, reverse=True):
        loads[loads.index(min(loads))] += work
    return max(loads)


def lattice_blocks(plan, workers):
    """Blocks (Windows, row by row) that cover plan.area, for `workers` processes of one core each; and
    the tiles each needs, in the same order."""
    area = plan.area
    narrowest = math.ceil(area.width / LARGEST_WIDTH)
    side = math.sqrt(workers * (1 + MORE_BLOCKS))
    shapes = {(rows, cols) for rows in range(1, math.ceil(side * area.height / max(area.width, 1)) + 2)
              for cols in range(narrowest, narrowest + math.ceil(side * area.width / max(area.height, 1)) + 2)
              if rows * cols <= max(workers * (1 + MORE_BLOCKS), narrowest * rows)}
    row_seams = {rows: _seams(plan, 0, rows) for rows, _ in shapes}
    col_seams = {cols: _seams(plan, 1, cols) for _, cols in shapes}
    known, best = {}, None
    for rows, cols in sorted(shapes):
        blocks = [Window(top, left, bottom - top, right - left)
                  for top, bottom in zip(row_seams[rows], row_seams[rows][1:])
                  for left, right in zip(col_seams[cols], col_seams[cols][1:])]
        if max(block.width for block in blocks) > LARGEST_WIDTH and cols > narrowest:
            continue
        tiles = [known.setdefault(block, block_tiles(plan, block)) for block in blocks]
        works = [len(needed) for needed in tiles]
        score = (_makespan(works, workers), sum(works), len(blocks))
        if best is None or score < best[0]:
            best = score, blocks, tiles
    return best[1], best[2]
