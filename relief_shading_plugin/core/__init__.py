"""The Qt-free core of Neural Hillshade: numpy, GDAL, onnxruntime and pyproj only.

Its public face is public.py's, re-exported here: the adapters import `relief_shading_plugin.core`
and nothing under it. The face loads on first use, so that importing a GDAL-free module under the
core (training from an arrays file on a machine without GDAL) does not import GDAL."""
import importlib

from .model import ReliefModel
from .normalise import normalise_elevation
from .sampling import reflect
from .tiling import TileGeometry

_HERE = ["ReliefModel", "TileGeometry", "normalise_elevation", "reflect"]


def __getattr__(name):
    if name == "__all__" or not name.startswith("__"):   # introspection's dunders never load the face
        public = importlib.import_module(".public", __name__)
        if name == "__all__":
            return sorted([*public.__all__, *_HERE])
        if name in public.__all__:
            return getattr(public, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
