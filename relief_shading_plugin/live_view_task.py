"""One shading of the live view (or its Save as GeoTIFF) in the background: core.shade_dem in a QgsTask,
so that QGIS never freezes; cancelling the task makes the core stop (its Report asks the task)."""
import traceback
from dataclasses import dataclass
from typing import Optional

from qgis.core import Qgis, QgsMessageLog, QgsProcessingFeedback, QgsTask

from .core import Cancelled, ColourTable, ShadeOptions, ShadingError, shade_dem
from .shade_algorithm import FeedbackReport

TITLE = "Neural Hillshade"


@dataclass(frozen=True)
class Shading:
    """The one call of shade_dem that a view (or a save) makes: the algorithm's, given these values."""
    dem: str
    output: str
    model: str
    options: ShadeOptions
    colours: Optional[ColourTable] = None   # the colour relief in RGBA; None: the grey shading


class TaskReport(FeedbackReport):
    """The core's report of a task, through a feedback that the task cancels (ShadingTask.cancel);
    warnings are also kept for the status line."""

    def __init__(self, task):
        super().__init__(QgsProcessingFeedback())
        self.task = task
        self.feedback.progressChanged.connect(task.setProgress)
        self.warnings = []

    def warning(self, message):
        super().warning(message)
        self.warnings.append(message)

    def cancelled(self):
        hook = ShadingTask.test_hook_on_asked_to_stop   # read once: a test may take it away meanwhile
        if hook is not None:
            hook(self.task)
        return super().cancelled()


class ShadingTask(QgsTask):
    """Runs `shading` (with `cache`) and then calls `on_done(task)` in the main thread, where `outcome` is
    "shaded" (then `result` holds the core's ShadeResult), "cancelled" or "failed" (then `error` holds
    what went wrong, in the core's words). Read the task's attributes there: QGIS deletes the task after."""

    # A test hook, None outside the tests: called with the task, in the task's thread, each time the core
    # asks whether to stop, so that a test can hold a view mid-run (until it has started a newer one).
    test_hook_on_asked_to_stop = None

    def __init__(self, description, shading, cache, on_done):
        super().__init__(description, QgsTask.Flag.CanCancel)
        self.shading, self.cache, self.on_done = shading, cache, on_done
        self.report = TaskReport(self)
        self.outcome, self.result, self.error = None, None, None

    def run(self):
        shading = self.shading
        try:
            self.result = shade_dem(shading.dem, shading.output, shading.model, shading.options, self.report,
                                    cache=self.cache, colours=shading.colours)
            self.outcome = "shaded"
        except Cancelled:
            self.outcome = "cancelled"
        except ShadingError as error:
            self.outcome, self.error = "failed", str(error)
        except Exception as error:  # noqa: BLE001 (a task must not raise; the log keeps the traceback)
            QgsMessageLog.logMessage(traceback.format_exc(), TITLE, Qgis.MessageLevel.Critical)
            self.outcome, self.error = "failed", f"The shading failed: {error} (the log, tab {TITLE}, has details)."
        return self.outcome == "shaded"

    def cancel(self):
        self.report.feedback.cancel()   # the core asks the feedback
        super().cancel()

    def finished(self, result):
        if self.outcome is None:   # cancelled before it started
            self.outcome = "cancelled"
        self.on_done(self)
