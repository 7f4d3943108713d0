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
import sysconfig
import tempfile
import threading

import numpy

PACKAGE = "onnxruntime"
FOLDER = os.path.join("python", "dependencies", "neural_hillshade")   # inside a QGIS profile
PIP_OPTIONS = ["--disable-pip-version-check", "--no-input", "--progress-bar", "off"]

# the profile folder of the QGIS this process runs (set by add_to_path), for the hand-install hint
_profile = {"folder": None}


class InstallError(Exception):
    """pip failed or was cancelled, or onnxruntime does not import afterwards; says what to do by hand."""


def target_folder(profile_folder):
    """Where onnxruntime goes: a folder of the QGIS profile (QgsApplication.qgisSettingsDirPath())."""
    return os.path.normpath(os.path.join(profile_folder, FOLDER))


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


def python_candidates():
    """Where the Python interpreter of this process lies. Inside QGIS, sys.executable is the QGIS
    binary: the interpreter is python.exe in sys.prefix on Windows (OSGeo4W's apps/Python3xx),
    bin/python3 beside the binary in QGIS.app on macOS, and bin/python3 in sys.exec_prefix elsewhere
    (/usr on Linux, or a virtual environment)."""
    if sys.platform == "win32":
        return [os.path.join(sys.exec_prefix, "python.exe"), os.path.join(sys.base_exec_prefix, "python.exe"),
                os.path.join(os.path.dirname(sys.executable), "python.exe")]
    candidates = [os.path.join(sys.exec_prefix, "bin", "python3"), os.path.join(sys.base_exec_prefix, "bin", "python3")]
    if sys.platform == "darwin":
        candidates.insert(0, os.path.join(os.path.dirname(sys.executable), "bin", "python3"))
    return candidates


def find_python():
    """The first of python_candidates() that exists, else None."""
    return next((candidate for candidate in python_candidates() if os.path.isfile(candidate)), None)


def requirements():
    """onnxruntime, with numpy held at the version this Python runs (numpy 2 breaks GDAL and QGIS)."""
    return [PACKAGE, f"numpy=={numpy.__version__}"]


def resolve_command(python, report):
    """pip's plan, as JSON in the file report: what it would install for onnxruntime into this Python."""
    return [python, "-m", "pip", "install", "--dry-run", "--quiet", "--report", report, *PIP_OPTIONS, *requirements()]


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


def install_hint():
    """The commands that install onnxruntime by hand for this Python, as the end of a sentence: inside
    QGIS into the profile's dependency folder (what install() does), else into this Python; and offline."""
    packages = " ".join(requirements())
    windows = sys.platform == "win32"
    python = "python" if windows else find_python() or python_candidates()[0]
    run = f"{'open the OSGeo4W Shell and run' if windows else 'run'}: {python} -m pip install "
    into_python = packages
    if not windows and sys.prefix == sys.base_prefix:   # a system Python: the user's site-packages
        managed = os.path.exists(os.path.join(sysconfig.get_path("stdlib"), "EXTERNALLY-MANAGED"))
        into_python = f"--user {'--break-system-packages ' if managed else ''}{packages}"
    offline = (f"offline: on a machine with internet, the same system and Python {platform.python_version()}, run "
               f"python -m pip download -d wheels {packages}, copy the folder wheels over and add --no-index "
               "--find-links wheels to the command")
    if not _profile["folder"]:
        return f"{run}{into_python} ({offline})"
    return (f"{run}--target \"{target_folder(_profile['folder'])}\" {packages} (into this QGIS profile, as the "
            f"one-click install does; or into that Python itself: {python} -m pip install {into_python}; {offline})")
