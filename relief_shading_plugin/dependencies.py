"""onnxruntime for the Python of QGIS, installed into the user's QGIS profile. No Qt: plugin.py asks
and shows the progress, this module does the work, and tests run it without a GUI.

The Python of QGIS is the system Python on Linux and the one QGIS ships on Windows and macOS, so
it is never changed: its pip installs what onnxruntime needs and that Python lacks into
<profile>/python/dependencies/neural_hillshade, which the plugin appends to sys.path at every start
(classFactory, before anything imports onnxruntime). Appended, the folder only adds packages: QGIS's
own, numpy first, stay the ones imported.

Two pip runs (pip 22.2 or newer): a dry run plans onnxruntime with numpy held at the version QGIS
runs, against what that Python has, so pip picks the newest onnxruntime that accepts that numpy and
lists only what is missing (never numpy, which is there); then pip installs exactly that list into
the folder (--no-deps). pip --target alone would resolve as if nothing were installed and put a
second numpy into the folder.
"""
import importlib
import importlib.util
import json
import os
import platform
import subprocess
import sys
import tempfile
import threading

import numpy

from .core import find_python, install_folder_from, install_hint, onnxruntime_requirements, python_candidates

PACKAGE = "onnxruntime"
FOLDER = os.path.join("python", "dependencies", "neural_hillshade")   # inside a QGIS profile
PIP_OPTIONS = ["--disable-pip-version-check", "--no-input", "--progress-bar", "off"]

# the profile folder of the QGIS this process runs (set by add_to_path and install)
_profile = {"folder": None}


class InstallError(Exception):
    """pip failed or was cancelled, or onnxruntime does not import afterwards; says what to do by hand."""


def target_folder(profile_folder):
    """Where onnxruntime goes: a folder of the QGIS profile (QgsApplication.qgisSettingsDirPath())."""
    return os.path.normpath(os.path.join(profile_folder, FOLDER))


# the hint to install onnxruntime by hand (the core's, also in its own messages) names the profile's folder
install_folder_from(lambda: _profile["folder"] and target_folder(_profile["folder"]))


def add_to_path(profile_folder):
    """Append the profile's dependency folder to sys.path, where it exists; returns the folder."""
    _profile["folder"] = profile_folder
    folder = target_folder(profile_folder)
    if os.path.isdir(folder) and folder not in sys.path:
        sys.path.append(folder)
        importlib.invalidate_caches()
    return folder


def onnxruntime_found():
    return importlib.util.find_spec(PACKAGE) is not None


def resolve_command(python, report):
    """pip's plan, as JSON in the file report: what it would install for onnxruntime into this Python."""
    return [python, "-m", "pip", "install", "--dry-run", "--quiet", "--report", report, *PIP_OPTIONS,
            *onnxruntime_requirements()]


def install_command(python, folder, pins):
    """pip installing exactly the planned name==version pins into folder."""
    return [python, "-m", "pip", "install", "--no-deps", "--upgrade", "--target", folder, *PIP_OPTIONS, *pins]


def planned_pins(report):
    """name==version of each package in pip's report; refuses a plan for a Python that is not this one."""
    with open(report, encoding="utf-8") as file:
        plan = json.load(file)
    pins = [f"{item['metadata']['name']}=={item['metadata']['version']}" for item in plan["install"]]
    version = plan["environment"]["python_full_version"]
    if version != platform.python_version() or any(pin.lower().startswith("numpy==") for pin in pins):
        raise InstallError(f"pip planned {', '.join(pins)} for Python {version}, but QGIS runs Python "
                           f"{platform.python_version()} with numpy {numpy.__version__}: it is not QGIS's Python. "
                           f"To install onnxruntime by hand, {install_hint()}.")
    return pins


def run_pip(command, log, cancelled):
    """Run pip, each line of its output to log; kill it when cancelled() turns true."""
    log("$ " + subprocess.list2cmdline(command))
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                               errors="replace", creationflags=getattr(subprocess, "CREATE_NO_WINDOW", 0))
    output = []

    def read():
        for line in process.stdout:
            output.append(line.rstrip())
            log(line.rstrip())

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    while True:
        try:
            process.wait(timeout=0.2)
            break
        except subprocess.TimeoutExpired:
            if cancelled():
                process.kill()
    reader.join()
    if cancelled():
        raise InstallError("The installation of onnxruntime was cancelled.")
    if process.returncode:
        last = next((line for line in reversed(output) if line.strip()), "no output")
        if "No module named pip" in last:   # Debian 13 installs QGIS without it
            raise InstallError(f"{command[0]} has no pip: install pip for it first (Debian, Ubuntu: apt install "
                               f"python3-pip) and install onnxruntime again, or by hand: {install_hint()}.")
        raise InstallError(f"pip failed ({last}). To install onnxruntime by hand, {install_hint()}.")


def install(profile_folder, log=print, cancelled=lambda: False):
    """Install onnxruntime for this Python into the profile's dependency folder with pip of QGIS's
    Python, put the folder on sys.path and import onnxruntime; returns its version. No restart needed."""
    _profile["folder"] = profile_folder   # the hints name its folder
    python = find_python()
    if python is None:
        raise InstallError(f"Found no Python interpreter of QGIS (looked for {', '.join(python_candidates())}). "
                           f"To install onnxruntime by hand, {install_hint()}.")
    folder = target_folder(profile_folder)
    log(f"Installing {PACKAGE} for {python} (numpy held at {numpy.__version__}) into {folder}")
    with tempfile.TemporaryDirectory() as scratch:
        report = os.path.join(scratch, "plan.json")
        run_pip(resolve_command(python, report), log, cancelled)
        pins = planned_pins(report)
    if pins:
        log("pip installs " + ", ".join(pins))
        run_pip(install_command(python, folder, pins), log, cancelled)
    add_to_path(profile_folder)
    try:
        onnxruntime = importlib.import_module(PACKAGE)
    except ImportError as error:
        raise InstallError(f"onnxruntime was installed into {folder} but does not import ({error}). To install it "
                           f"by hand, {install_hint()}.") from error
    log(f"{PACKAGE} {onnxruntime.__version__} imports from {os.path.dirname(onnxruntime.__file__)}")
    return onnxruntime.__version__

