"""Start the real desktop QGIS under Xvfb, with dist/neural_hillshade.zip (make package) installed
and enabled in a fresh profile, driven by desktop_qgis.py; it shades a copy of a DEM from
../shared/data/dems and grabs the dialog and the map.

    python tests/gui/run_desktop_qgis.py FOLDER [--dem NAME] [--offer] [--docs]

writes FOLDER/report.json and the screenshots. --offer starts QGIS with a Python that has no
onnxruntime (the system Python alone): the plugin's offer is answered Install, which runs pip.
--docs copies the screenshots to docs/qgis_*.png, for the README.
"""
import argparse
import json
import os
import shutil
import site
import subprocess
import tempfile
import zipfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ZIP = os.path.join(ROOT, "dist", "neural_hillshade.zip")
DEMS = os.path.join(ROOT, "..", "shared", "data", "dems")
DRIVER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "desktop_qgis.py")
SCREEN = "-screen 0 1400x900x24"


def fresh_profile(profiles):
    """A profile with the zip unpacked into python/plugins (as "Install from ZIP" does), enabled."""
    profile = os.path.join(profiles, "profiles", "default")
    with zipfile.ZipFile(ZIP) as archive:
        archive.extractall(os.path.join(profile, "python", "plugins"))
    os.makedirs(os.path.join(profile, "QGIS"))
    with open(os.path.join(profile, "QGIS", "QGIS3.ini"), "w") as settings:
        settings.write("[PythonPlugins]\nneural_hillshade=true\nprocessing=true\n")
    return profile


def run_qgis(driver, variable, settings, out, timeout, onnxruntime=True, screen=SCREEN):
    """Desktop QGIS under Xvfb, in a fresh profile with the plugin, running the script `driver` with
    `settings` (plus "out" and "gui", this folder) as JSON in the environment `variable`; its Python
    has this project's onnxruntime unless not `onnxruntime`. Returns (the finished xvfb-run process,
    the driver's report or None)."""
    os.makedirs(out, exist_ok=True)
    with tempfile.TemporaryDirectory() as work:
        profiles = os.path.join(work, "profiles")
        fresh_profile(profiles)
        settings = dict(settings, out=os.path.abspath(out), gui=os.path.dirname(DRIVER))
        env = dict(os.environ, QT_QPA_PLATFORM="xcb", PROJ_DATA="/usr/share/proj", GDAL_PAM_ENABLED="NO")
        env[variable] = json.dumps(settings)
        env.pop("PYTHONPATH", None)
        if onnxruntime:   # QGIS's Python is the system one: onnxruntime comes from this project's venv
            env["PYTHONPATH"] = os.pathsep.join(site.getsitepackages())
        command = ["xvfb-run", "--auto-servernum", "--server-args", screen, "qgis", "--profiles-path", profiles,
                   "--noversioncheck", "--nologo", "--code", driver]
        done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=timeout, cwd=work)
    report = os.path.join(out, "report.json")
    return done, (json.load(open(report)) if os.path.exists(report) else None)


def run_desktop_qgis(out, dem="mount_st_helens_volcano_30m", offer=False, timeout=240):
    """Returns (the finished xvfb-run process, the driver's report or None)."""
    with tempfile.TemporaryDirectory() as work:
        dem_copy = shutil.copy(os.path.join(DEMS, dem + ".tif"), work)
        return run_qgis(DRIVER, "NEURAL_HILLSHADE_DESKTOP", {"dem": dem_copy, "offer": offer}, out, timeout,
                        onnxruntime=not offer)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder")
    parser.add_argument("--dem", default="mount_st_helens_volcano_30m")
    parser.add_argument("--offer", action="store_true")
    parser.add_argument("--docs", action="store_true")
    options = parser.parse_args()
    finished, seen = run_desktop_qgis(options.folder, options.dem, options.offer)
    print(json.dumps(seen, indent=1) if seen else finished.stdout + finished.stderr)
    if options.docs and seen and "error" not in seen:
        for screenshot in seen["screenshots"]:
            shutil.copy(screenshot, os.path.join(ROOT, "docs", "qgis_" + os.path.basename(screenshot)))
    raise SystemExit(finished.returncode or not seen or "error" in seen)
