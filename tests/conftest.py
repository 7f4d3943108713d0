import os
import signal

import pytest
from hypothesis import HealthCheck, settings

from onnx_graphs import identity_crop, lambert_model, save
from rasters import dem

os.environ.setdefault("PROJ_DATA", "/usr/share/proj")
# a run started in the background (nohup, some CI runners) inherits SIGINT ignored, and so would every
# command a test starts: the Ctrl-C tests need it to reach them
signal.signal(signal.SIGINT, signal.default_int_handler)
os.environ["GDAL_PAM_ENABLED"] = "NO"   # never write .aux.xml beside the read-only shared data
# a shared, busy machine: judge properties, not how fast examples are drawn
settings.register_profile("shared_machine", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("shared_machine")


@pytest.fixture(scope="session")
def models(tmp_path_factory):
    """Paths of tiny exact models: identity crop (256 -> 156 cells) and Lambert shading from 315 degrees."""
    folder = tmp_path_factory.mktemp("models")
    return {"identity": save(identity_crop(), folder, "identity"),
            "lambert": save(lambert_model(), folder, "lambert")}


@pytest.fixture(scope="session")
def san_gabriel():
    return dem("san_gabriel_mountains_30m")
