"""What a run says, kept for tests to read: as the core's Report, or as QGIS's feedback for processing.run."""
import re

from relief_shading_plugin.core import Report


class Recorder(Report):
    """Keeps the core's messages (`infos`, `warnings`) and its progress (`fractions`)."""

    def __init__(self):
        self.infos, self.warnings, self.fractions = [], [], []

    def info(self, message):
        self.infos.append(message)

    def warning(self, message):
        self.warnings.append(message)

    def progress(self, fraction):
        self.fractions.append(fraction)

    @property
    def lines(self):
        """Every message, the infos then the warnings."""
        return self.infos + self.warnings

    def feedback(self):
        """QGIS's processing feedback that keeps what the algorithm pushes here, for processing.run."""
        from qgis.core import QgsProcessingFeedback   # here: the core's tests run without QGIS
        recorder = self

        class Feedback(QgsProcessingFeedback):
            def pushInfo(self, info):  # noqa: N802 (QGIS's names)
                recorder.info(info)

            def pushWarning(self, warning):  # noqa: N802
                recorder.warning(warning)

        return Feedback()


def water_levels(log):
    """The bodies' levels from the log's line: "Water: ... flattened to their shore level (555.98, ... m)"."""
    line = next(message for message in log.infos if message.startswith("Water: "))
    return [float(level) for level in re.search(r"shore level \(([^)]*) m\)", line).group(1).split(", ")]
