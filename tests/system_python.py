"""The system Python, QGIS's on Debian, which has no onnxruntime: where the plugin's installer runs pip."""
import subprocess

import pytest

from relief_shading_plugin import dependencies

SYSTEM_PYTHON = "/usr/bin/python3"   # the Python of QGIS on Debian


def system_python_lacks_onnxruntime():
    if subprocess.run([SYSTEM_PYTHON, "-c", "import onnxruntime"], capture_output=True).returncode == 0:
        pytest.skip(f"{SYSTEM_PYTHON} already imports onnxruntime: nothing to install")


def pip_reaches_the_registry(tmp_path):
    """Skips unless pip of the system Python can plan onnxruntime, i.e. reach the package registry."""
    system_python_lacks_onnxruntime()
    done = subprocess.run(dependencies.resolve_command(SYSTEM_PYTHON, str(tmp_path / "plan.json")),
                          capture_output=True, text=True)
    if done.returncode:
        pytest.skip("pip cannot reach the package registry: " + (done.stdout + done.stderr).strip().splitlines()[-1])
