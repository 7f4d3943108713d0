"""Start the real desktop QGIS under Xvfb with the packaged plugin (make package) and drive its dock
"Neural hillshade view" with live_view_driver.py, on a copy of a DEM.

    python tests/gui/run_live_view.py FOLDER [--dem NAME_OR_PATH] [--bench --views N] [--docs]

writes FOLDER/report.json, the views' files and the screenshots. --docs copies the screenshots to
docs/live_view*.png, for the README.
"""
import argparse
import json
import os
import shutil
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))   # as a script, from the tests and the bench
from run_desktop_qgis import DEMS, ROOT, run_qgis  # noqa: E402

DRIVER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "live_view_driver.py")
BENCH_SCREEN = "-screen 0 1800x1100x24"   # room for a 1000 x 700 canvas beside the dock


def run_live_view(out, dem="san_gabriel_mountains_30m", bench=False, views=10, timeout=400):
    """(the finished xvfb-run process, the driver's report or None); `dem` a name in ../shared/data/dems
    or a path, copied first."""
    with tempfile.TemporaryDirectory() as work:
        source = dem if os.path.exists(dem) else os.path.join(DEMS, dem + ".tif")
        settings = {"dem": shutil.copy(source, work), "mode": "bench" if bench else "test", "views": views}
        return run_qgis(DRIVER, "NEURAL_HILLSHADE_LIVE", settings, out, timeout,
                        **({"screen": BENCH_SCREEN} if bench else {}))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder")
    parser.add_argument("--dem", default="san_gabriel_mountains_30m")
    parser.add_argument("--bench", action="store_true")
    parser.add_argument("--views", type=int, default=10)
    parser.add_argument("--docs", action="store_true")
    options = parser.parse_args()
    finished, seen = run_live_view(options.folder, options.dem, options.bench, options.views)
    print(json.dumps(seen, indent=1) if seen else finished.stdout + finished.stderr)
    if options.docs and seen and "error" not in seen:
        for screenshot in seen["screenshots"]:
            shutil.copy(screenshot, os.path.join(ROOT, "docs", os.path.basename(screenshot)))
    raise SystemExit(finished.returncode or not seen or "error" in seen)
