"""Build the shipped analytic model: Lambertian shading written as a fixed ONNX graph.

It is not a neural network: it follows the model contract (normalised elevation in, central
crop of shading out) with fixed convolution kernels, so that the plugin works end to end and
tests can check light direction exactly. Run: python models/build_analytic_model.py
"""
import math
import os
import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from relief_shading_plugin.core.slope import HORN_EAST, HORN_NORTH  # noqa: E402

OPSET = 17


def contract_model(nodes, initializers, metadata, border):
    """An ONNX model with the contract's input, output, central crop, clip and metadata.

    `nodes` map the input "elevation" to a full-size "raw" shading; the crop and clip are added.
    """
    crop = [numpy_helper.from_array(np.array(v, np.int64), name) for name, v in
            (("crop_starts", [border, border]), ("crop_ends", [-border or np.iinfo(np.int64).max] * 2),
             ("crop_axes", [2, 3]))]
    nodes = nodes + [
        helper.make_node("Slice", ["raw", "crop_starts", "crop_ends", "crop_axes"], ["cropped"]),
        helper.make_node("Clip", ["cropped", "zero", "one"], ["shading"]),
    ]
    initializers = initializers + crop + [numpy_helper.from_array(np.float32(0), "zero"),
                                          numpy_helper.from_array(np.float32(1), "one")]
    graph = helper.make_graph(
        nodes, "relief_shading",
        [helper.make_tensor_value_info("elevation", TensorProto.FLOAT, ["N", 1, "H", "W"])],
        [helper.make_tensor_value_info("shading", TensorProto.FLOAT, ["N", 1, "h", "w"])],
        initializers)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)])
    onnx.helper.set_model_props(model, {key: str(value) for key, value in metadata.items()})
    onnx.checker.check_model(model)
    return model


def lambert_model(gain=30.0, azimuth=315.0, altitude=45.0, input_size=256, border=16, **metadata):
    """Lambertian reflection of a surface whose slope is `gain` x the normalised elevation step per cell."""
    az, alt = math.radians(azimuth), math.radians(altitude)
    light = np.array([math.sin(az) * math.cos(alt), math.cos(az) * math.cos(alt)], np.float32)
    gradient = np.stack([HORN_EAST, HORN_NORTH])[:, None] * np.float32(gain)           # 2 x 1 x 3 x 3
    nodes = [
        helper.make_node("Conv", ["elevation", "gradient"], ["pq"], pads=[1, 1, 1, 1]),
        # n . L with n = (-p, -q, 1) / |(-p, -q, 1)|
        helper.make_node("Conv", ["pq", "minus_light"], ["numerator"], pads=[0, 0, 0, 0]),
        helper.make_node("Add", ["numerator", "light_z"], ["lit"]),
        helper.make_node("Mul", ["pq", "pq"], ["pq2"]),
        helper.make_node("ReduceSum", ["pq2", "channel_axis"], ["slope2"], keepdims=1),
        helper.make_node("Add", ["slope2", "one"], ["norm2"]),
        helper.make_node("Sqrt", ["norm2"], ["norm"]),
        helper.make_node("Div", ["lit", "norm"], ["raw"]),
    ]
    initializers = [
        numpy_helper.from_array(gradient, "gradient"),
        numpy_helper.from_array(-light.reshape(1, 2, 1, 1), "minus_light"),
        numpy_helper.from_array(np.float32(math.sin(alt)), "light_z"),
        numpy_helper.from_array(np.array([1], np.int64), "channel_axis"),
    ]
    props = dict(name="Analytic Lambert (not a neural network)",
                 description=f"Lambertian shading, light from azimuth {azimuth:g} and altitude {altitude:g} "
                             f"degrees, slopes exaggerated {gain:g} x the normalised elevation step per cell. "
                             "A fixed formula, shipped so the plugin works without a trained network.",
                 input_tile_size=input_size, output_tile_size=input_size - 2 * border, cell_size_m=30,
                 light_azimuth=azimuth, k_min=0, k_max=1, attribution="Neural Hillshade project",
                 license="MIT")
    props.update(metadata)
    return contract_model(nodes, initializers, props, border)


if __name__ == "__main__":
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "analytic_lambert.onnx")
    onnx.save(lambert_model(), path)
    print(path)
