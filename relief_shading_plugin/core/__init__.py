"""The Qt-free core of Neural Hillshade: numpy, GDAL, onnxruntime and pyproj only."""
from .errors import Cancelled, ShadingError
from .model import ReliefModel, load_model
from .normalise import normalise_elevation
from .shade import Report, ShadeOptions, ShadeResult, shade_dem
from .tiling import TileGeometry, reflect

__all__ = ["Cancelled", "ReliefModel", "Report", "ShadeOptions", "ShadeResult", "ShadingError", "TileGeometry",
           "load_model", "normalise_elevation", "reflect", "shade_dem"]
