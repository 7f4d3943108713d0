import os

import pytest

from onnx_graphs import identity_crop, lambert_model, save
from rasters import dem

os.environ.setdefault("PROJ_DATA", "/usr/share/proj")
os.environ["GDAL_PAM_ENABLED"] = "NO"   # never write .aux.xml beside the read-only shared data


@pytest.fixture(scope="session")
def models(tmp_path_factory):
    """Paths of tiny exact models: identity crop (256 -> 156 cells) and Lambert shading from 315 degrees."""
    folder = tmp_path_factory.mktemp("models")
    return {"identity": save(identity_crop(), folder, "identity"),
            "lambert": save(lambert_model(), folder, "lambert")}


@pytest.fixture(scope="session")
def san_gabriel():
    return dem("san_gabriel_mountains_30m")
