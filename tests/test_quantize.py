"""models/quantize_int8.py on real DEM tiles: it keeps a faithful int8 model and refuses a broken one."""
import os

import pytest

from onnx_graphs import identity_crop, lambert_model, save
from quantize_int8 import quantize
from rasters import dem
from relief_shading_plugin.core import ShadingError
from relief_shading_plugin.core.model import model_file


@pytest.fixture
def dems():
    return [dem("san_gabriel_mountains_30m"), dem("dallas_flat_lowland_3arcsec")]


def test_a_faithful_int8_model_is_kept_beside_the_float_one(tmp_path, dems):
    float_model = save(identity_crop(), tmp_path, "identity")
    path, difference = quantize(float_model, dems)
    assert path == model_file(float_model, "int8") and os.path.exists(path)
    assert difference < 1.0


def test_an_int8_model_that_strays_from_the_float_one_is_refused(tmp_path, dems):
    """Lambert shading computed from 8-bit elevation breaks down (here into NaN): refused, not kept."""
    float_model = save(lambert_model(gain=300.0), tmp_path, "lambert")
    with pytest.raises(ShadingError, match="grey levels on average .* it was not kept"):
        quantize(float_model, dems)
    assert os.listdir(tmp_path) == ["lambert.onnx"]
