"""An ONNX relief-shading model and its contract.

Contract: one float32 input N x 1 x H x W of normalised elevation (H, W multiples of 32) and one
float32 output N x 1 x h x w, the central crop of the input tile, with shading in [0, 1].
`metadata_props` describe the model (see REQUIRED_METADATA); an optional `z_range` (the training
elevations mapped to k 0-1, "min max" in metres) lets the core choose the k range for each DEM.
"""
import functools
import math
import os
import platform
import threading
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .devices import CPU_PROVIDER, DEVICES, GPU_PROVIDERS, execution_providers  # noqa: F401 (DEVICES: the core's names)
from .errors import ShadingError
from .onnxruntime_install import install_hint
from .parameters import named, parameter_named
from .tiling import TileGeometry

DEFAULT_MODEL = "neural_swisstopo_smr100"   # the network trained on swisstopo relief
SIDE_BY_SIDE = 4   # tiles shaded at once at most, each on threads / 4 of the cores
REQUIRED_METADATA = ("name", "description", "input_tile_size", "output_tile_size", "cell_size_m",
                     "light_azimuth", "k_min", "k_max", "attribution", "license")


def _import_onnxruntime():
    try:
        import onnxruntime
    except ImportError as error:
        raise ShadingError("Neural Hillshade needs the Python package onnxruntime, which the Python "
                           f"of QGIS cannot import ({error}). Restart desktop QGIS to be offered a one-click "
                           f"install into your QGIS profile. To install it by hand, {install_hint()}; "
                           "then restart QGIS.") from error
    return onnxruntime


def session_options(onnxruntime, threads=None):
    """`threads`: the cores the session may use (default: all of this computer's); a process that shares
    the computer with others, such as a Dask worker, sets its own share."""
    options = onnxruntime.SessionOptions()
    options.graph_optimization_level = onnxruntime.GraphOptimizationLevel.ORT_ENABLE_ALL
    options.intra_op_num_threads = threads or os.cpu_count() or 1
    return options


@dataclass(frozen=True)
class ModelInfo:
    name: str
    description: str
    tiles: TileGeometry
    cell_size_m: float
    light_azimuth: float
    k_min: float
    k_max: float
    attribution: str
    license: str
    dynamic_size: bool   # whether the graph accepts tiles larger than input_tile_size
    # metres of the training elevations mapped to k 0-1 (optional metadata z_range "min max"); with it
    # the k range is chosen per DEM (normalise.automatic_k_range), without it k_min / k_max are the defaults
    training_relief_m: Optional[float] = None


class ReliefModel:
    """A validated onnxruntime session with the model's metadata."""

    def __init__(self, path, session, info, metadata, threads):
        self.path, self.session, self.info, self.metadata = path, session, info, metadata
        self.threads = threads
        self._input = session.get_inputs()[0].name
        self._side, self._making = None, threading.Lock()

    @property
    def provider(self):
        """The execution provider that runs the network (the first that onnxruntime started)."""
        return self.session.get_providers()[0]

    def describe_device(self):
        gpu = GPU_PROVIDERS.get(self.provider)
        where = f"on {gpu}" if gpu else f"on the CPU with {self.threads} threads"
        return f"The network runs {where} (onnxruntime {self.provider})."

    @property
    def tiles_at_once(self):
        """Tiles a run shades side by side (run(side_by_side=True)): one a thread on the CPU, at most
        SIDE_BY_SIDE (each holds its layers in memory); one at a time on a GPU."""
        return min(self.threads, SIDE_BY_SIDE) if self.provider == CPU_PROVIDER else 1

    def _side_by_side(self):
        """The network in a session of threads / tiles_at_once threads, made once (the first tiles ask for it
        at the same time). Tiles side by side never wait for each other, where one tile on all threads
        waits for the slowest thread at every layer (README, Speed); their cells are the same bit for bit
        (onnxruntime splits no sum over threads)."""
        with self._making:
            if self._side is None:
                onnxruntime = _import_onnxruntime()
                options = session_options(onnxruntime, max(1, self.threads // self.tiles_at_once))
                self._side = onnxruntime.InferenceSession(self.path, sess_options=options, providers=[CPU_PROVIDER])
            return self._side

    def run(self, batch, side_by_side=False):
        """Shade a float32 batch N x 1 x H x W; returns N x 1 x (H - 2b) x (W - 2b). `side_by_side`: one of
        tiles_at_once calls made at the same time from as many threads."""
        session = self._side_by_side() if side_by_side and self.tiles_at_once > 1 else self.session
        return session.run(None, {self._input: batch})[0]


def _number(metadata, key, path):
    try:
        return float(metadata[key])
    except ValueError:
        raise ShadingError(f"The model {path} has metadata {key}={metadata[key]!r}, which is not a number.")


def _read_info(metadata, path, input_shape):
    missing = [key for key in REQUIRED_METADATA if key not in metadata]
    if missing:
        raise ShadingError(f"The model {path} lacks the metadata {', '.join(missing)}; a Neural Hillshade "
                           "model must carry " + ", ".join(REQUIRED_METADATA) + ".")
    sizes = [_number(metadata, key, path) for key in ("input_tile_size", "output_tile_size")]
    if any(size != int(size) for size in sizes):
        raise ShadingError(f"The model {path} has tile sizes {sizes} that are not whole numbers.")
    try:
        tiles = TileGeometry(int(sizes[0]), int(sizes[1]), blend=0)
    except ShadingError as error:
        raise ShadingError(f"The model {path} does not fit: {error}")
    return ModelInfo(
        name=metadata["name"], description=metadata["description"], tiles=tiles,
        cell_size_m=_number(metadata, "cell_size_m", path),
        light_azimuth=_number(metadata, "light_azimuth", path),
        k_min=_number(metadata, "k_min", path), k_max=_number(metadata, "k_max", path),
        attribution=metadata["attribution"], license=metadata["license"],
        dynamic_size=not all(isinstance(d, int) for d in input_shape[2:]),
        training_relief_m=_training_relief(metadata, path))


def _training_relief(metadata, path):
    if "z_range" not in metadata:
        return None
    try:
        z_min, z_max = map(float, metadata["z_range"].split())
    except ValueError:
        raise ShadingError(f"The model {path} has metadata z_range={metadata['z_range']!r}; it must be two "
                           "numbers, the lowest and highest training elevation in metres.")
    if not z_max > z_min:
        raise ShadingError(f"The model {path} has metadata z_range={metadata['z_range']!r}, an empty range.")
    return z_max - z_min


INT8_SUFFIX = ".int8.onnx"
PRECISIONS = parameter_named("precision").choices


def fast_int8_cpu():
    """Whether the CPU has int8 dot-product instructions (x86 VNNI or AMX, ARM64), where a quantised
    model can run faster than the float one (platform.md measured 2-2.6x for a plain U-Net; the int8
    tool keeps a quantised model only where it stays faithful)."""
    if platform.machine().lower() in ("arm64", "aarch64"):
        return True
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            flags = next((line for line in cpuinfo if line.startswith("flags")), "").split()
    except OSError:
        return False
    return bool({"avx512_vnni", "avx_vnni", "amx_int8"} & set(flags))


def model_file(path, precision="auto"):
    """The file to run: the model, or its int8 sibling (MODEL.int8.onnx) where that is faster."""
    if precision not in PRECISIONS:
        raise ShadingError(f"The precision {precision!r} is not one of {', '.join(PRECISIONS)}.")
    quantised = path[:-len(".onnx")] + INT8_SUFFIX if path.endswith(".onnx") else None
    if precision == "int8":
        if not quantised or not os.path.isfile(quantised):
            raise ShadingError(f"The model {path} has no int8 version ({quantised}); make one with "
                               "models/quantize_int8.py or choose the float precision.")
        return quantised
    if precision == "auto" and quantised and os.path.isfile(quantised) and fast_int8_cpu():
        onnxruntime = _import_onnxruntime()
        if execution_providers(onnxruntime.get_available_providers()) == [CPU_PROVIDER]:
            return quantised
    return path


def load_model(path, threads=None, device="auto"):
    """Open and validate a model (running on `threads` cores, see session_options, and on `device`, see
    execution_providers); a ShadingError says plainly what does not fit the contract."""
    onnxruntime = _import_onnxruntime()
    providers = execution_providers(onnxruntime.get_available_providers(), device)
    if not os.path.isfile(path):
        raise ShadingError(f"The model file {path} does not exist.")
    options = session_options(onnxruntime, threads)
    try:
        session = onnxruntime.InferenceSession(path, sess_options=options, providers=providers)
    except Exception as error:
        raise ShadingError(f"The model file {path} is not a readable ONNX model ({error}).") from error
    if device == "gpu" and session.get_providers()[0] not in GPU_PROVIDERS:
        raise ShadingError(f"{named('device')} is gpu and onnxruntime offers {providers[0]}, but it did not start "
                           "(its libraries, such as CUDA 12 and cuDNN 9 for NVIDIA GPUs, may be missing; QGIS's log "
                           f"or the terminal shows onnxruntime's reason). Choose {named('device')} auto or cpu.")
    inputs, outputs = session.get_inputs(), session.get_outputs()
    if len(inputs) != 1 or len(outputs) != 1:
        raise ShadingError(f"The model {path} has {len(inputs)} inputs and {len(outputs)} outputs; "
                           "a relief-shading model has one of each.")
    for role, arg in (("input", inputs[0]), ("output", outputs[0])):
        if arg.type != "tensor(float)" or len(arg.shape) != 4 or arg.shape[1] not in (1, "1"):
            raise ShadingError(f"The model {path} has the {role} {arg.name} of type {arg.type} and shape "
                               f"{arg.shape}; it must be float32 N x 1 x H x W.")
    metadata = session.get_modelmeta().custom_metadata_map
    info = _read_info(metadata, path, inputs[0].shape)
    model = ReliefModel(path, session, info, metadata, options.intra_op_num_threads)
    size = info.tiles.input_size
    try:
        probe = model.run(np.zeros((1, 1, size, size), np.float32))
    except Exception as error:
        raise ShadingError(f"The model {path} fails on a {size} x {size} tile ({error}).") from error
    expected = (1, 1, info.tiles.output_size, info.tiles.output_size)
    if probe.shape != expected:
        raise ShadingError(f"The model {path} returns a {probe.shape} tile for a {size} x {size} input; "
                           f"its metadata promise {expected} (the central crop).")
    return model


def models_folder():
    """The shipped models: inside the plugin folder once packaged, beside it in the source tree."""
    plugin = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    packaged = os.path.join(plugin, "models")
    return packaged if os.path.isdir(packaged) else os.path.join(os.path.dirname(plugin), "models")


def shipped_models():
    """{name: path} of the shipped models, the default (trained) model first."""
    folder = models_folder()
    names = sorted(f[:-5] for f in os.listdir(folder) if f.endswith(".onnx") and not f.endswith(INT8_SUFFIX)) \
        if os.path.isdir(folder) else []
    names.sort(key=lambda name: name != DEFAULT_MODEL)
    return {name: os.path.join(folder, name + ".onnx") for name in names}


@functools.lru_cache(maxsize=16)
def _metadata(path, modified):
    """A model file's metadata, read once per version of the file (`modified`: its time stamp)."""
    session = _import_onnxruntime().InferenceSession(path, providers=[CPU_PROVIDER])
    return dict(session.get_modelmeta().custom_metadata_map)


def model_for_map_scale(models, map_scale):
    """The path, among the networks in `models` ({name: path}, e.g. shipped_models()), whose training
    cells are nearest (by ratio) to the cells that `map_scale` asks for (scale.cell_size_for_scale);
    networks are the models that name their training relief (metadata z_range)."""
    from .scale import cell_size_for_scale
    wanted, fits = cell_size_for_scale(map_scale), []
    for path in models.values():
        metadata = _metadata(path, os.path.getmtime(path))
        if "z_range" in metadata and "cell_size_m" in metadata:
            fits.append((abs(math.log(float(metadata["cell_size_m"]) / wanted)), path))
    if not fits:
        raise ShadingError(f"No network among the models names its training cells; choose {named('model')} "
                           "yourself.")
    return min(fits)[1]


def choose_model(models, name=None, path=None, map_scale=None, report=None):
    """The model file of a run: `path` (MODEL_FILE) where given, else the shipped model `name` (MODEL) of
    `models` (shipped_models()); with MODEL left out, the network for MAP_SCALE (model_for_map_scale),
    or the default. `report` says which network the scale chose, or fits it better than the one named."""
    if path:
        return path
    if not models:
        raise ShadingError(f"No model is installed in the models folder; give {named('model_file')}.")
    fitting = model_for_map_scale(models, map_scale) if map_scale is not None else None
    fitting_name = fitting and os.path.basename(fitting)[:-len(".onnx")]
    scale = fitting and f"{named('map_scale')} 1:{map_scale:,.0f}"
    if name is None:
        if fitting:
            report.info(f"{named('model')} left out: for {scale}, the shipped network trained on the cells nearest "
                        f"that scale, {fitting_name}.")
        return fitting or next(iter(models.values()))
    if fitting and fitting_name != name and name != "analytic_lambert":
        report.info(f"For {scale} the shipped network {fitting_name}, trained on the cells nearest that scale, fits "
                    "better: choose it as the shading model.")
    return models[name]
