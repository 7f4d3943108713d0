"""onnxruntime installed into a QGIS profile by the plugin's installer (relief_shading_plugin/
dependencies.py), for real: pip of the system Python (QGIS's on Debian, which has no onnxruntime)
installs into a fresh profile, and qgis_process then shades with it. pip's cache (~/.cache/pip)
keeps the download between runs."""
import json
import os
import re
import subprocess
import sys
import zipfile

import numpy as np
import pytest
from osgeo import gdal

from qgis_run import PLUGIN, ROOT, qgis_environment
from rasters import dem
from relief_shading_plugin import dependencies
from system_python import SYSTEM_PYTHON, pip_reaches_the_registry, system_python_lacks_onnxruntime

gdal.UseExceptions()

ZIP = os.path.join(ROOT, "dist", "neural_hillshade.zip")


@pytest.fixture
def clean_path(monkeypatch):
    monkeypatch.setattr(sys, "path", list(sys.path))
    monkeypatch.setitem(dependencies._profile, "folder", None)


def test_the_profile_folder_is_appended_to_sys_path_once_it_exists(tmp_path, clean_path):
    profile = str(tmp_path / "profiles" / "default")
    folder = dependencies.target_folder(profile)
    assert folder == os.path.join(profile, "python", "dependencies", "neural_hillshade")
    python = os.path.join(sys.exec_prefix, "bin", "python3")   # this venv's
    hint = dependencies.install_hint()   # outside QGIS: no profile to name
    assert hint.startswith(f"run: {python} -m pip install onnxruntime numpy=={np.__version__} (offline: ")
    assert dependencies.add_to_path(profile) == folder and folder not in sys.path
    os.makedirs(folder)
    with open(os.path.join(folder, "probe_module.py"), "w") as module:
        module.write("X = 1\n")
    dependencies.add_to_path(profile)
    dependencies.add_to_path(profile)
    assert sys.path[-1] == folder and sys.path.count(folder) == 1   # after every package this Python has
    assert __import__("probe_module").X == 1
    del sys.modules["probe_module"]
    hint = dependencies.install_hint()
    assert hint.startswith(f'run: {python} -m pip install --target "{folder}" onnxruntime numpy=={np.__version__} (')
    assert f"into that Python itself: {python} -m pip install onnxruntime numpy=={np.__version__}; offline" in hint
    assert "--no-index --find-links wheels" in hint


def test_a_plan_for_another_python_or_with_numpy_is_refused(tmp_path):
    def plan(version, *pins):
        path = tmp_path / "plan.json"
        path.write_text(json.dumps({"environment": {"python_full_version": version}, "install": [
            {"metadata": {"name": name, "version": pinned}} for name, pinned in (pin.split("==") for pin in pins)]}))
        return str(path)

    here = ".".join(map(str, sys.version_info[:3]))
    assert dependencies.planned_pins(plan(here, "onnxruntime==1.32.0", "flatbuffers==26.1")) == [
        "onnxruntime==1.32.0", "flatbuffers==26.1"]
    with pytest.raises(dependencies.InstallError, match="it is not QGIS's Python"):
        dependencies.planned_pins(plan("3.9.0", "onnxruntime==1.32.0"))
    with pytest.raises(dependencies.InstallError, match="it is not QGIS's Python"):
        dependencies.planned_pins(plan(here, "onnxruntime==1.32.0", "numpy==2.4.0"))


def test_failing_pip_says_what_to_run_by_hand():
    lines = []
    with pytest.raises(dependencies.InstallError, match=r"pip failed \(no such option: --bogus\)\. To install "
                                                        r"onnxruntime by hand, run: "):
        dependencies.run_pip([sys.executable, "-m", "pip", "install", "--bogus"], lines.append, lambda: False)
    assert lines[0].startswith("$ ") and "--bogus" in lines[0]


def test_cancel_stops_pip():
    with pytest.raises(dependencies.InstallError, match="was cancelled"):
        dependencies.run_pip([sys.executable, "-c", "import time; time.sleep(30)"], lambda line: None, lambda: True)


def test_offline_the_installation_fails_with_the_commands_to_run_by_hand(tmp_path):
    system_python_lacks_onnxruntime()
    profile = str(tmp_path / "profile")
    env = dict(os.environ, PIP_CONFIG_FILE=os.devnull, PIP_NO_INDEX="1", PYTHONPATH=ROOT)   # pip finds no package
    env.pop("PIP_FIND_LINKS", None)
    code = ("import sys; from relief_shading_plugin import dependencies\n"
            "try:\n    dependencies.install(sys.argv[1], log=lambda line: None)\n"
            "except dependencies.InstallError as error:\n    print(error)\n")
    said = subprocess.run([SYSTEM_PYTHON, "-c", code, profile], env=env, capture_output=True, text=True,
                          check=True).stdout
    folder = dependencies.target_folder(profile)
    assert said.startswith("pip failed (ERROR: No matching distribution found for onnxruntime). To install "
                           f'onnxruntime by hand, run: {SYSTEM_PYTHON} -m pip install --target "{folder}" onnxruntime '
                           f"numpy=={np.__version__} (into this QGIS profile")
    assert "--no-index --find-links wheels" in said and not os.path.exists(folder)


def qgis_process_bin(arguments, env):
    done = subprocess.run(["qgis_process.bin", *arguments], env=env, capture_output=True, text=True)
    return done, done.stdout + done.stderr


@pytest.mark.slow
def test_install_into_a_fresh_profile_then_qgis_process_shades(tmp_path):
    pip_reaches_the_registry(tmp_path)
    plugins, config = tmp_path / "plugins", tmp_path / "config"
    with zipfile.ZipFile(ZIP) as archive:
        archive.extractall(plugins)
    env = qgis_environment(str(plugins), str(config))
    env.pop("PYTHONPATH")   # QGIS's own Python only, as a user has it: no onnxruntime
    profile = str(config / "profiles" / "default")   # QGIS_CUSTOM_CONFIG_PATH's profile
    folder = dependencies.target_folder(profile)
    source, output = str(tmp_path / "dem.tif"), str(tmp_path / "shaded.tif")
    with open(dem("mount_st_helens_volcano_30m"), "rb") as original, open(source, "wb") as copy:
        copy.write(original.read())
    shade = ["run", "neuralhillshade:shade", "--", f"INPUT={source}", f"OUTPUT={output}"]
    assert qgis_process_bin(["plugins", "enable", PLUGIN], env)[0].returncode == 0

    done, said = qgis_process_bin(shade, env)
    assert done.returncode != 0 and "needs the Python package onnxruntime" in said
    assert f'{SYSTEM_PYTHON} -m pip install --target "{folder}" onnxruntime numpy=={np.__version__}' in said

    # what the plugin's Install button runs, in QGIS's Python, from the packaged plugin
    code = ("import sys; from neural_hillshade import dependencies\n"
            "print('installed', dependencies.install(sys.argv[1]))\n"
            "import numpy, onnxruntime; print('numpy', numpy.__version__, numpy.__file__)\n")
    installed = subprocess.run([SYSTEM_PYTHON, "-c", code, profile], env=dict(env, PYTHONPATH=str(plugins)),
                               capture_output=True, text=True)
    assert installed.returncode == 0, installed.stdout + installed.stderr
    assert "installed 1." in installed.stdout and f"imports from {folder}{os.sep}onnxruntime" in installed.stdout
    assert f"numpy {np.__version__} /usr/lib/python3/dist-packages/numpy" in installed.stdout   # QGIS's own
    contents = os.listdir(folder)
    assert "onnxruntime" in contents and not any(name.lower().startswith("numpy") for name in contents)
    assert subprocess.run([SYSTEM_PYTHON, "-c", "import onnxruntime"], capture_output=True).returncode != 0

    done, said = qgis_process_bin(shade, env)
    assert done.returncode == 0, said
    shaded = gdal.Open(output)
    assert (shaded.RasterXSize, shaded.RasterYSize) == (327, 468)
    assert shaded.GetRasterBand(1).ReadAsArray().max() > 200


def test_a_python_without_pip_is_told_to_get_pip_first(clean_path, tmp_path, monkeypatch):
    subprocess.run([SYSTEM_PYTHON, "-m", "venv", "--without-pip", str(tmp_path / "bare")], check=True)
    python = str(tmp_path / "bare" / "bin" / "python3")
    monkeypatch.setattr(dependencies, "find_python", lambda: python)
    with pytest.raises(dependencies.InstallError, match=rf"^{re.escape(python)} has no pip: install pip for it "
                                                        r"first \(Debian, Ubuntu: apt install python3-pip\)"):
        dependencies.install(str(tmp_path / "profile"), log=lambda line: None)
