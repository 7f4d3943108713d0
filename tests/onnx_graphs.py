"""Tiny exact models built with onnx.helper, written to files for the real loader."""
import os
import sys

import onnx
from onnx import helper

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "models"))
from build_analytic_model import contract_model, lambert_model  # noqa: E402

METADATA = dict(name="identity crop", description="returns the normalised elevation of the central crop",
                input_tile_size=256, output_tile_size=156, cell_size_m=30, light_azimuth=315, k_min=0,
                k_max=1, attribution="test", license="MIT")


def identity_crop(input_size=256, border=50, **metadata):
    """Output = input's central crop: every shaded cell shows the normalised elevation it came from."""
    props = {**METADATA, "input_tile_size": input_size, "output_tile_size": input_size - 2 * border, **metadata}
    return contract_model([helper.make_node("Identity", ["elevation"], ["raw"])], [], props, border)


def save(model, folder, name):
    path = os.path.join(str(folder), name + ".onnx")
    onnx.save(model, path)
    return path


__all__ = ["identity_crop", "lambert_model", "save"]
