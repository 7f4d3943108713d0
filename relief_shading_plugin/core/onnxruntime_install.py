"""How to install onnxruntime by hand for the Python of this process, as the end of a sentence. The
core's message when onnxruntime does not import ends with it, and so do the messages of the plugin's
installer (relief_shading_plugin/dependencies.py), which installs onnxruntime into a folder of the
QGIS profile and names that folder here (install_folder_from), so that the hint names it too."""
import os
import platform
import sys
import sysconfig

import numpy

# where the plugin's installer puts onnxruntime, as a function: the folder, or None (none, as outside QGIS)
_install_folder = {"of": lambda: None}


def install_folder_from(folder_of):
    """Have install_hint name `folder_of()` (a folder, or None for none) as where onnxruntime goes."""
    _install_folder["of"] = folder_of


def onnxruntime_requirements():
    """onnxruntime, with numpy held at the version this Python runs (numpy 2 breaks GDAL and QGIS)."""
    return ["onnxruntime", f"numpy=={numpy.__version__}"]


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


def install_hint():
    """The commands that install onnxruntime by hand for this Python, as the end of a sentence: into the
    installer's folder where it named one (what its one-click install does), else into this Python; and
    offline."""
    packages = " ".join(onnxruntime_requirements())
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
    folder = _install_folder["of"]()
    if not folder:
        return f"{run}{into_python} ({offline})"
    return (f"{run}--target \"{folder}\" {packages} (into this QGIS profile, as the one-click install does; or "
            f"into that Python itself: {python} -m pip install {into_python}; {offline})")
