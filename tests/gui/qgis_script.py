"""What the scripts that drive a real desktop QGIS share (desktop_qgis.py, live_view_driver.py): a
scenario is a generator that yields the seconds to wait, run step by step on QGIS's event loop; its
report goes to FOLDER/report.json ("error" holds the traceback of a failure) and QGIS quits. A Gate
set as a test hook holds a task's thread where the scenario needs it held."""
import json
import os
import threading
import time
import traceback

from qgis.core import (QgsApplication, QgsColorRampShader, QgsGradientColorRamp, QgsGradientStop, QgsProject,
                       QgsRasterShader, QgsSingleBandPseudoColorRenderer)
from qgis.PyQt.QtCore import QTimer
from qgis.PyQt.QtGui import QColor


def save(widget, folder, name, report):
    path = os.path.join(folder, name)
    assert widget.grab().save(path), f"could not write {path}"
    report.setdefault("screenshots", []).append(path)


def wait_for(condition, seconds, what):
    """Yields (to the event loop) until condition() returns something true, which it returns."""
    deadline = time.monotonic() + seconds
    while True:
        found = condition()
        if found:
            return found
        if time.monotonic() > deadline:
            raise TimeoutError(f"waited {seconds} s for {what}")
        yield 0.2


class Gate:
    """A hook called in other threads: holds the first caller (its argument) at its `at_call`-th call until
    released, at most HOLD_SECONDS (a script that failed must not hang QGIS)."""

    HOLD_SECONDS = 120

    def __init__(self, at_call):
        self.at_call, self.held, self.calls = at_call, None, 0
        self.reached, self.released = threading.Event(), threading.Event()

    def __call__(self, caller):
        if self.held is None:
            self.held = caller
        if caller is self.held:
            self.calls += 1
            if self.calls == self.at_call:
                self.reached.set()
                self.released.wait(self.HOLD_SECONDS)


def tint(layer):
    """Hypsometric colours under the shading, as a map would have them."""
    stats = layer.dataProvider().bandStatistics(1)
    colours = ["#5d8c4a", "#a9c07a", "#e8dca0", "#c8a27a", "#f4f1ec"]
    ramp = QgsGradientColorRamp(QColor(colours[0]), QColor(colours[-1]), False,
                                [QgsGradientStop(i / 4, QColor(c)) for i, c in enumerate(colours[1:-1], 1)])
    shader = QgsColorRampShader(stats.minimumValue, stats.maximumValue, ramp)
    shader.classifyColorRamp(5)
    raster_shader = QgsRasterShader()
    raster_shader.setRasterShaderFunction(shader)
    layer.setRenderer(QgsSingleBandPseudoColorRenderer(layer.dataProvider(), 1, raster_shader))


def run_scenario(steps, report, folder):
    """Run the next part of the scenario after the delay the previous part yielded; then write the
    report and quit."""
    try:
        QTimer.singleShot(int(next(steps) * 1000), lambda: run_scenario(steps, report, folder))
        return
    except StopIteration:
        pass
    except Exception:  # noqa: BLE001 (everything that went wrong goes into the report)
        report["error"] = traceback.format_exc()
    with open(os.path.join(folder, "report.json"), "w") as file:
        json.dump(report, file, indent=1)
    QgsProject.instance().clear()   # QGIS 3.22 crashes when it quits with layers still loaded
    QgsApplication.exit(1 if "error" in report else 0)
