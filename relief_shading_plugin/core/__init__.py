"""The Qt-free core of Neural Hillshade: numpy, GDAL, onnxruntime and pyproj only.

Its public face is public.py's, re-exported here: the adapters import `relief_shading_plugin.core`
and nothing under it."""
from .model import ReliefModel
from .normalise import normalise_elevation
from .public import *  # noqa: F401,F403 (the public face)
from .public import __all__ as _public
from .sampling import reflect
from .tiling import TileGeometry

__all__ = sorted([*_public, "ReliefModel", "TileGeometry", "normalise_elevation", "reflect"])
