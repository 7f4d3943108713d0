"""What a run can keep for the next one in the same process: the onnxruntime sessions, each DEM's
scan (its elevation range) and its resampled pyramid. The live view keeps one for all its views, so
that a view does only the work that its own cells need."""


class ShadingCache:
    """Kept between runs of one process. `folder`: where the pyramids of DEMs without overviews go
    (the QGIS profile's cache); None keeps sessions and scans only."""

    def __init__(self, folder=None):
        self.folder = folder
