"""Which of onnxruntime's execution providers runs the network: the CPU, or a GPU where one is offered."""
import platform

from .errors import ShadingError
from .parameters import named, parameter_named

DEVICES = parameter_named("device").choices
# onnxruntime's GPU providers, preferred in this order: NVIDIA (onnxruntime-gpu), DirectX 12 on Windows
# (onnxruntime-directml), Apple's Core ML (in onnxruntime's macOS build)
GPU_PROVIDERS = {"CUDAExecutionProvider": "an NVIDIA GPU (CUDA)", "DmlExecutionProvider": "a DirectX 12 GPU "
                 "(DirectML)", "CoreMLExecutionProvider": "the Apple GPU and Neural Engine (Core ML)"}
CPU_PROVIDER = "CPUExecutionProvider"


def gpu_package_hint(system=None):
    """Which onnxruntime package brings a GPU on this operating system."""
    system = system or platform.system()
    if system == "Darwin":
        return ("onnxruntime's own macOS build brings Core ML: install the onnxruntime package from PyPI "
                "(pip install onnxruntime) in the Python that runs Neural Hillshade (QGIS's, or the command "
                "line's), on macOS 11 or later")
    if system == "Windows":
        return ("install onnxruntime-gpu (NVIDIA GPUs, with CUDA 12 and cuDNN 9) or onnxruntime-directml (any "
                "DirectX 12 GPU) in place of onnxruntime in the Python that runs Neural Hillshade (QGIS's, or the "
                "command line's)")
    return ("install onnxruntime-gpu (NVIDIA GPUs, with CUDA 12 and cuDNN 9) in place of onnxruntime in the Python "
            "that runs Neural Hillshade (QGIS's, or the command line's)")


def execution_providers(available, device="auto"):
    """The providers to ask onnxruntime for, given those it offers (get_available_providers()):
    "cpu" the CPU only; "gpu" the first GPU it offers, else an error naming the package that brings one;
    "auto" that GPU where there is one, else the CPU. The CPU always comes last, for what a GPU lacks."""
    if device not in DEVICES:
        raise ShadingError(f"{named('device')} must be one of {', '.join(DEVICES)}, not {device!r}.")
    gpus = [provider for provider in GPU_PROVIDERS if provider in available]
    if device == "gpu" and not gpus:
        raise ShadingError(f"{named('device')} is gpu, but this onnxruntime offers no GPU (only "
                           f"{', '.join(available)}). To shade on a GPU, {gpu_package_hint()}; or choose "
                           f"{named('device')} auto or cpu.")
    return ([] if device == "cpu" else gpus[:1]) + [CPU_PROVIDER]
