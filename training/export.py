"""Checkpoint -> ONNX model of the plugin's contract: input "elevation" N x 1 x H x W, output
"shading" = the central crop, clipped to [0, 1]; dynamic N, H, W; metadata as strings, at least the
core's REQUIRED_METADATA (relief_shading_plugin/core/model.py holds the contract).

    python -m training.export CHECKPOINT OUTPUT.onnx [--raw]

The averaged (EMA) weights by default; --raw exports the optimiser's last weights instead.
"""
import argparse
import os
import re
import warnings

import onnx
import torch

from relief_shading_plugin.core.model import REQUIRED_METADATA
from relief_shading_plugin.core.tiling import TileGeometry
from training.config import Config
from training.model import Shader, network


def crs_of(state):
    """The CRS's name a checkpoint records; older checkpoints only hold its WKT, which GDAL names."""
    if "crs" in state:
        return state["crs"]
    from training.prepare import crs_name   # GDAL: exporting a new checkpoint needs none
    return crs_name(state["srs_wkt"])


def architecture(cfg):
    if not cfg.slope_features:
        return "U-Net (Jenny et al. 2020)"
    return ("U-Net" + (" on 2 x 2 cells" if cfg.coarse_unet else "") + " with fixed slope features correcting a "
            "Lambert shading" + ("; detail from a learnt mix of Lambert shadings" if cfg.detail_mix else "")
            + ("; the U-Net adds nothing finer than 80 m" if cfg.detail_mix and cfg.broad_unet else ""))


def export(checkpoint_path, onnx_path, weights="ema_model"):
    state = torch.load(checkpoint_path, weights_only=False, map_location="cpu")   # a GPU run's too
    cfg = Config(**state["config"])
    geometry = TileGeometry(cfg.input_size, cfg.output_size)
    unet = network(cfg, state["z_range"])
    unet.load_state_dict(state[weights])
    shader = Shader(unet, geometry.border).eval()
    # torch.export's exporter (the TorchScript one is deprecated), at opset 18: it cannot write Pad for 17
    with warnings.catch_warnings():   # torch 2.13 deep-copies its own tree specs, which it calls deprecated
        warnings.filterwarnings("ignore", re.escape("`isinstance(treespec, LeafSpec)` is deprecated"), FutureWarning)
        torch.onnx.export(shader, (torch.zeros(1, 1, cfg.input_size, cfg.input_size),), onnx_path, dynamo=True,
                          opset_version=18, input_names=["elevation"], output_names=["shading"], verbose=False,
                          dynamic_shapes={"elevation": {0: "n", 2: "height", 3: "width"}}, external_data=False)
    model = onnx.load(onnx_path)
    for node in model.graph.node:   # the exporter's notes: stack traces naming this machine's paths
        node.ClearField("metadata_props")
    z_min, z_max = state["z_range"]
    regions = "; ".join(f"{os.path.basename(source['dem'])} "
                        + (source["train_region"] if isinstance(source["train_region"], str)
                           else " ".join(map(str, source["train_region"]))) for source in cfg.sources)
    metadata = {
        "name": cfg.name, "description": cfg.description,
        "input_tile_size": cfg.input_size, "output_tile_size": cfg.output_size,
        "cell_size_m": f"{cfg.cell_size:g}", "light_azimuth": 315, "k_min": 0, "k_max": 1,
        "attribution": cfg.full_attribution, "license": cfg.license,
        "training_region": f"{regions} ({crs_of(state)})",
        "training_steps": state["step"], "width": cfg.channels[0],
        "channels": " ".join(map(str, cfg.channels)), "upsampling": cfg.upsampling,
        "lights": " ".join(map(str, cfg.lights)) if cfg.slope_features else "",
        "architecture": architecture(cfg),
        "z_range": f"{z_min:.3f} {z_max:.3f}", "z_min": f"{z_min:.3f}", "z_max": f"{z_max:.3f}",
        "weights": "exponential moving average" if weights == "ema_model" else "last step",
    }
    missing = [key for key in REQUIRED_METADATA if key not in metadata]   # the contract is the core's
    assert not missing, f"the export lacks the metadata the core requires: {missing}"
    onnx.helper.set_model_props(model, {k: str(v) for k, v in metadata.items()})
    onnx.checker.check_model(model)
    onnx.save(model, onnx_path)
    return onnx_path


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("checkpoint")
    p.add_argument("onnx")
    p.add_argument("--raw", action="store_true", help="export the last weights, not their average")
    args = p.parse_args()
    export(args.checkpoint, args.onnx, "model" if args.raw else "ema_model")
