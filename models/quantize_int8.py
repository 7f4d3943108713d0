"""Static int8 quantisation of a relief-shading model, calibrated on real DEM tiles.

    python models/quantize_int8.py MODEL.onnx [DEM.tif ...]

Writes MODEL.int8.onnx beside MODEL.onnx (QDQ, per-channel weights). The plugin uses it in place
of the float model where the CPU has int8 dot-product instructions. Calibration tiles are cut from
the given DEMs (default: every DEM in ../shared/data/dems) and normalised as for shading.
"""
import glob
import os
import sys
import tempfile

import numpy as np
from onnxruntime.quantization import (CalibrationDataReader, QuantFormat, QuantType, quant_pre_process,
                                      quantize_static)
from osgeo import gdal

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from relief_shading_plugin.core import load_model, normalise_elevation  # noqa: E402

DEMS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "data", "dems")
TILES_PER_DEM = 6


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
                        weight_type=QuantType.QInt8)
    import onnx   # the quantiser drops the contract's metadata: copy it over
    quantized = onnx.load(output_path)
    onnx.helper.set_model_props(quantized, dict(model.metadata, precision="int8"))
    onnx.save(quantized, output_path)
    load_model(output_path)
    return output_path


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    print(quantize(sys.argv[1], sys.argv[2:] or sorted(glob.glob(os.path.join(DEMS, "*.tif")))))
