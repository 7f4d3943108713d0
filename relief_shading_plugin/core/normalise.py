"""How elevations become network input: one definition for training and inference."""
import numpy as np

from .errors import ShadingError


def check_k_range(k_min, k_max):
    if not (0.0 <= k_min <= 1.0 and 0.0 <= k_max <= 1.0):
        raise ShadingError(f"K_MIN ({k_min}) and K_MAX ({k_max}) must lie between 0 and 1.")
    if k_min >= k_max:
        raise ShadingError(f"K_MIN ({k_min}) must be smaller than K_MAX ({k_max}).")


def check_z_range(z_min, z_max):
    if z_min >= z_max:
        raise ShadingError(f"Z_MIN ({z_min}) must be smaller than Z_MAX ({z_max}); leave both empty "
                           "to use the raster's own elevation range.")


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
