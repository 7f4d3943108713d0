"""How elevations become network input: one definition for training and inference."""
import numpy as np

from .errors import ShadingError
from .parameters import named


def check_k_range(k_min, k_max):
    if not (0.0 <= k_min <= 1.0 and 0.0 <= k_max <= 1.0):
        raise ShadingError(f"{named('k_min')} ({k_min}) and {named('k_max')} ({k_max}) must lie between 0 and 1.")
    if k_min >= k_max:
        raise ShadingError(f"{named('k_min')} ({k_min}) must be smaller than {named('k_max')} ({k_max}).")


def check_z_range(z_min, z_max):
    if z_min >= z_max:
        raise ShadingError(f"{named('z_min')} ({z_min}) must be smaller than {named('z_max')} ({z_max}); leave "
                           "both empty to use the raster's own elevation range.")


EXAGGERATION_POWER = 1 / 3   # coarser cells: relief exaggerated by the cube root of the cell ratio


def automatic_k_range(z_range, cell_m, training_relief_m, training_cell_m, k_min=None, k_max=None):
    """The relative elevation range [k_min, k_max] for elevations z_range = (lowest, highest), in metres.

    A network learns what a step of normalised elevation between two cells means on its training
    data: `training_relief_m` metres over the k range 0-1, on cells of `training_cell_m`. Metres
    become k at the rate that lets the network see slopes as steep as they are,
        k per metre = 1 / training_relief_m * training_cell_m / cell_m,
    times a vertical exaggeration of (cell_m / training_cell_m) ** (1/3): slopes measured over coarse
    cells are gentler than the terrain's, and cartographers exaggerate small-scale relief (30 m cells:
    x1.44; 90 m: x2.1). Where k starts: at the elevation above sea level, k = z * rate, so that
    lowlands sit low on the network's scale and mountains high, and separate sheets of one DEM get
    the same k for the same elevation; terrain that would pass k = 1 is lowered just enough to fit
    (and below sea level raised to 0). A given k_min or k_max anchors the range instead.
    Returns (k_min, k_max, rate in k per metre).
    """
    rate = (training_cell_m / cell_m) ** (1 - EXAGGERATION_POWER) / training_relief_m
    span = max((z_range[1] - z_range[0]) * rate, 1e-6)
    if k_max is not None and k_min is None:
        return max(0.0, k_max - span), k_max, rate
    if k_min is None:
        k_min = min(max(z_range[0] * rate, 0.0), max(1.0 - span, 0.0))
    return k_min, min(1.0, k_min + span), rate


def normalise_elevation(z, z_min, z_max, k_min=0.0, k_max=1.0):
    """Map elevations linearly from [z_min, z_max] to [k_min, k_max] as float32.

    z_min and z_max are ONE range for the whole raster (or for a set of adjacent rasters), never
    per tile, so that neighbouring tiles get the same input for the same elevation. A constant
    raster (z_min == z_max) maps to the middle of [k_min, k_max] instead of dividing by zero.
    """
    z = np.asarray(z, dtype=np.float64)
    if z_max == z_min:
        return np.full(z.shape, (k_min + k_max) / 2, dtype=np.float32)
    scale = (k_max - k_min) / (z_max - z_min)
    return ((z - z_min) * scale + k_min).astype(np.float32)
