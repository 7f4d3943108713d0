"""What training reads, as arrays: the prepared pairs and where they are learnt from and validated on.

GDAL-free, so that a machine with torch but no GDAL trains from an arrays file (training/arrays.py);
training/prepare.py and training/regions.py make these from the GeoTIFFs.
"""
from dataclasses import dataclass
from typing import NamedTuple, Optional

import numpy as np
from scipy import ndimage

from training.degrade import Softening


@dataclass
class Pair:
    dem: np.ndarray          # float64 metres, NaN where the DEM has no data
    relief: np.ndarray       # float64 in [0, 1], NaN where the relief has no data
    masks: dict              # region name -> boolean mask on the grid
    geotransform: tuple
    srs_wkt: str
    crs: str                 # the CRS's short name (EPSG:2056) for the model's metadata
    z_range: tuple           # min and max of the whole DEM file: the normalisation range

    @property
    def cell_size(self):
        return self.geotransform[1]

    def filled_dem(self):
        """The DEM with holes filled by the nearest cell, so that every cell can be shaded."""
        hole = np.isnan(self.dem)
        if not hole.any():
            return self.dem
        index = ndimage.distance_transform_edt(hole, return_distances=False, return_indices=True)
        return self.dem[tuple(index)]

    def window(self, name):
        """Row and column slices of the bounding box of a region's mask."""
        rows, cols = np.nonzero(self.masks[name])
        return slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1)


class TrainingSource(NamedTuple):
    """A DEM source's pair over its train region, the loss weight of its flat cells (< 2 degrees), and
    the softening of its DEM tiles (None: learnt as they are)."""
    pair: Pair
    flat_weight: float = 1.0
    softening: Optional[Softening] = None


class PreparedData(NamedTuple):
    """All a run reads: a TrainingSource per DEM source, the validation pairs by name, and gdaldem's
    8-bit hillshades of each validation strip by baseline name (the yardsticks of its figures)."""
    sources: list
    validation: dict
    hillshades: dict


def training_range(pairs):
    """The normalisation range: lowest and highest elevation of the train regions of all pairs
    (never the validation region's), one range for every DEM source."""
    values = np.concatenate([pair.dem[pair.masks["train"] & ~np.isnan(pair.dem)] for pair in pairs])
    return float(values.min()), float(values.max())


def slope_degrees(dem, cell_size):
    """Slope by central differences, as the yardstick computes it (NaN where the DEM has none)."""
    gy, gx = np.gradient(dem, cell_size)
    return np.degrees(np.arctan(np.hypot(gx, gy)))
