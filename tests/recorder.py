"""A core Report that keeps what the core says, for tests to read."""
from relief_shading_plugin.core import Report


class Recorder(Report):
    def __init__(self):
        self.infos, self.warnings = [], []

    def info(self, message):
        self.infos.append(message)

    def warning(self, message):
        self.warnings.append(message)
