"""Static int8 quantisation of a relief-shading model, calibrated on real DEM tiles.

    python models/quantize_int8.py MODEL.onnx [DEM.tif ...]

Writes MODEL.int8.onnx beside MODEL.onnx (QDQ, per-channel weights) and keeps it only if its
shading stays within MAX_DIFFERENCE grey levels of the float one. The plugin uses it in place
of the float model where the CPU has int8 dot-product instructions. Calibration tiles are cut from
the given DEMs (default: every DEM in ../shared/data/dems) and normalised as for shading.
"""
import glob
import os
import sys
import tempfile

import numpy as np
import onnx
from onnxruntime.quantization import (CalibrationDataReader, QuantFormat, QuantType, quant_pre_process,
                                      quantize_static)
from osgeo import gdal

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from relief_shading_plugin.core import ShadingError, load_model, normalise_elevation  # noqa: E402

gdal.UseExceptions()

DEMS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "data", "dems")
TILES_PER_DEM = 6
MAX_DIFFERENCE = 2.0   # mean grey levels (of 255) between the int8 and the float shading


def calibration_tiles(dem_paths, size, seed=0):
    """Random tiles of each DEM, normalised with that DEM's own elevation range as when shading it."""
    rng = np.random.default_rng(seed)
    for path in dem_paths:
        dataset = gdal.Open(path)
        band = dataset.GetRasterBand(1)
        z = band.ReadAsArray().astype(np.float64)
        valid = band.GetMaskBand().ReadAsArray() > 0
        z_min, z_max = z[valid].min(), z[valid].max()
        z[~valid] = z_min
        z = np.pad(z, [(0, max(0, size - s)) for s in z.shape], mode="reflect")
        for _ in range(TILES_PER_DEM):
            row, col = (rng.integers(0, s - size + 1) for s in z.shape)
            tile = z[row:row + size, col:col + size]
            yield normalise_elevation(tile, z_min, z_max)[None, None]


def slope_path(model_path):
    """Nodes that compute fixed slope features from the raw elevation (training's SlopeShading):
    the ancestors of a Concat that takes the input itself. They stay in float: 8-bit elevation
    would erase the per-cell steps that the gradients amplify."""
    graph = onnx.load(model_path).graph
    elevation = graph.input[0].name
    features = next((n for n in graph.node if n.op_type == "Concat" and elevation in n.input), None)
    if features is None:
        return []
    producers = {output: node for node in graph.node for output in node.output}
    path, pending = {}, list(features.input)
    while pending:
        node = producers.get(pending.pop())
        if node is not None and node.name not in path:
            path[node.name] = node
            pending.extend(node.input)
    return list(path)


def mean_difference(float_model, int8_model, tiles):
    """Mean absolute difference of the two models' shadings, in grey levels of 255."""
    return float(np.mean([np.abs(float_model.run(tile) - int8_model.run(tile)).mean() * 255 for tile in tiles]))


class Tiles(CalibrationDataReader):
    def __init__(self, name, tiles):
        self.batches = iter({name: tile} for tile in tiles)

    def get_next(self):
        return next(self.batches, None)


def quantize(model_path, dem_paths, output_path=None):
    model = load_model(model_path)
    output_path = output_path or model_path[:-len(".onnx")] + ".int8.onnx"
    with tempfile.TemporaryDirectory() as workdir:
        prepared = os.path.join(workdir, "prepared.onnx")
        quant_pre_process(model_path, prepared, skip_symbolic_shape=True)   # H and W are dynamic
        tiles = calibration_tiles(dem_paths, model.info.tiles.input_size)
        quantize_static(prepared, output_path, Tiles(model.session.get_inputs()[0].name, tiles),
                        quant_format=QuantFormat.QDQ, per_channel=True, activation_type=QuantType.QUInt8,
                        weight_type=QuantType.QInt8, nodes_to_exclude=slope_path(prepared))
    quantized = onnx.load(output_path)   # the quantiser drops the contract's metadata: copy it over
    onnx.helper.set_model_props(quantized, dict(model.metadata, precision="int8"))
    onnx.save(quantized, output_path)
    difference = mean_difference(model, load_model(output_path),
                                 list(calibration_tiles(dem_paths, model.info.tiles.input_size, seed=1)))
    if not difference <= MAX_DIFFERENCE:   # NaN too
        os.remove(output_path)   # PRECISION=auto would pick it up
        raise ShadingError(f"The int8 model differs from {model_path} by {difference:.1f} grey levels on "
                           f"average (at most {MAX_DIFFERENCE} allowed); it was not kept.")
    return output_path, difference


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    path, difference = quantize(sys.argv[1], sys.argv[2:] or sorted(glob.glob(os.path.join(DEMS, "*.tif"))))
    print(f"{path}: {difference:.2f} grey levels from the float model on average")
