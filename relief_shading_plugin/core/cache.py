"""What a run can keep for the next one in the same process: the onnxruntime sessions, each DEM's
scan (its elevation range), its pyramid of overviews, the water burnt on each grid and the blocks of
each grid filled around its holes. The live view keeps one for all its views, so that a view does only
the work that its own cells need.

Entries are keyed by the file and its version (size and modification time): a DEM or a model
rewritten on disk is read again.

It keeps files and plain values, never an open GDAL dataset: each run opens its own and closes them
as it ends. QgsApplication.exitQgis() closes every dataset GDAL has open, and a Python handle still
held on one then crashes the interpreter as it exits (a script or a test session that keeps a cache,
as the live view does, past QGIS's exit)."""
import collections
import copy
import hashlib
import os
import shutil
import tempfile
import threading

from osgeo import gdal

PYRAMID_FACTOR = 2      # cells at least this many times the DEM's: resampled from the pyramid
SMALLEST_LEVEL = 256    # cells a side of the pyramid's coarsest level
FILLS_KEPT = 256 * 2 ** 20   # bytes of filled blocks kept, over all grids; the least recently used go first


def _version(path):
    """A file's identity and version; a path that is no file (a /vsi path, a URL) is its own key."""
    try:
        stat = os.stat(path)
    except OSError:
        return (path,)
    return (os.path.realpath(path), stat.st_size, stat.st_mtime_ns)


def _name(key):
    return hashlib.sha1(repr(key).encode()).hexdigest()[:16]


class ShadingCache:
    """Kept between runs of one process (threads may share it). `folder`: where the pyramids of DEMs
    go, kept from one session to the next (the QGIS profile's cache); None: no pyramids, every view
    resamples from the DEM's own cells. The blocks filled around holes stay in memory, for as long as
    the cache, at most FILLS_KEPT bytes of them."""

    def __init__(self, folder=None):
        self.folder = folder
        self._lock = threading.Lock()
        self._models, self._scans, self._pyramids, self._water = {}, {}, {}, {}
        self._scratch = None   # a folder of its own for the water, gone with the cache
        # filled blocks, (source's key, block) -> (values, valid), the least recently used first
        self._fills, self._fill_locks, self._fill_bytes = collections.OrderedDict(), {}, 0

    def _kept(self, store, key, make):
        with self._lock:
            if key in store:
                return store[key]
        value = make()   # outside the lock: a slow scan does not hold up another run's model
        with self._lock:
            return store.setdefault(key, value)

    def model(self, path, device, load):
        """The model at `path` on `device`, loaded by load() once per version of the file."""
        return self._kept(self._models, (_version(path), device), load)

    def scan(self, path, band, height, width, scan):
        """The scan of band `band` of the DEM at `path`, by scan(path, band, height, width), once."""
        return self._kept(self._scans, (_version(path), band, height, width),
                          lambda: scan(path, band, height, width))

    def fills(self, dem, source):
        """The blocks of `source` (filling.source_identity: the DEM, or its VRT on a grid) filled around
        the holes of the DEM `dem` (a DemFile), kept per version of the DEM's file (KeptFills)."""
        key = (_version(dem.path), dem.band, source)
        with self._lock:
            return KeptFills(self, key, self._fill_locks.setdefault(key, threading.Lock()))

    def _filled(self, key, blocks):
        with self._lock:
            found = {block: self._fills[key, block] for block in blocks if (key, block) in self._fills}
            for block in found:
                self._fills.move_to_end((key, block))
        return found

    def _keep_filled(self, key, filled):
        with self._lock:
            for block, arrays in filled.items():
                self._fills[key, block] = arrays
                self._fill_bytes += sum(array.nbytes for array in arrays)
            while self._fill_bytes > FILLS_KEPT:
                self._fill_bytes -= sum(array.nbytes for array in self._fills.popitem(last=False)[1])

    def water(self, dem, options, grid, burn):
        """The water of `options` (WATER, its layer, as nodata) on `grid` of the DEM at `dem`, burnt by
        burn(folder) once per version of both files, into a folder that lasts as long as the cache. Each
        run gets a copy of its own: the handle on the mask that a Water opens when read is the run's."""
        key = (_version(dem), _version(options.water), options.water_layer, options.water_nodata, options.z_factor,
               grid)   # the levels are metres: Z_FACTOR changes them
        return copy.copy(self._kept(self._water, key, lambda: burn(self._scratch_folder())))

    def _scratch_folder(self):
        with self._lock:
            if self._scratch is None:
                self._scratch = tempfile.TemporaryDirectory(prefix="neural_hillshade_cache_")
        return tempfile.mkdtemp(dir=self._scratch.name)

    def pyramid(self, dataset, band, native, grid):
        """Band `band` of `dataset` with overviews (a VRT beside its .ovr in the folder, made once per
        version of the DEM and opened for each run: the caller's own dataset), to resample from where
        the grid's cells are at least PYRAMID_FACTOR times the DEM's; None where they are finer, where
        the DEM has overviews of its own (GDAL reads those) or where there is no folder."""
        coarser = min(grid.cell_x / native.cell_x, grid.cell_y / native.cell_y)
        if self.folder is None or coarser < PYRAMID_FACTOR or \
                dataset.GetRasterBand(band).GetOverviewCount():
            return None
        key = (_version(dataset.GetDescription()), band)
        path = self._kept(self._pyramids, key, lambda: self._build(dataset, band, key))
        return path and gdal.Open(path)

    def _build(self, dataset, band, key):
        """The path of the pyramid's VRT (None: the DEM is too small for any level)."""
        levels, side = [], min(dataset.RasterXSize, dataset.RasterYSize)
        while side // 2 ** (len(levels) + 1) >= SMALLEST_LEVEL:
            levels.append(2 ** (len(levels) + 1))
        if not levels:
            return None
        folder = os.path.join(self.folder, _name(key))
        if not os.path.exists(os.path.join(folder, "dem.vrt.ovr")):
            os.makedirs(self.folder, exist_ok=True)
            building = tempfile.mkdtemp(prefix=os.path.basename(folder) + ".", dir=self.folder)
            try:
                vrt = gdal.BuildVRT(os.path.join(building, "dem.vrt"), dataset, bandList=[band])
                _overviews(vrt, levels)
                vrt = None
                os.replace(building, folder)   # whole, or not at all
            except OSError:
                if not os.path.exists(os.path.join(folder, "dem.vrt.ovr")):   # not another process's
                    raise
            finally:
                shutil.rmtree(building, ignore_errors=True)
        return os.path.join(folder, "dem.vrt")


class KeptFills:
    """The blocks of one source filled around its holes that a ShadingCache keeps, as arrays (values,
    valid) by block: get() those kept of some blocks, keep() new ones. `lock`: held by the one run at a
    time that fills blocks of this source, so that the next one takes them."""

    def __init__(self, cache, key, lock):
        self._cache, self._key, self.lock = cache, key, lock

    def get(self, blocks):
        return self._cache._filled(self._key, blocks)

    def keep(self, filled):
        self._cache._keep_filled(self._key, filled)


def _overviews(dataset, levels):
    """Averaged overviews in an external .ovr, compressed: a third as many cells as the DEM. The
    floating-point predictor for float elevations, differences for integer ones (GDAL 3.13 refuses
    the floating-point predictor on an integer band)."""
    floating = gdal.GetDataTypeName(dataset.GetRasterBand(1).DataType).startswith("Float")
    options = {"COMPRESS_OVERVIEW": "DEFLATE", "PREDICTOR_OVERVIEW": "3" if floating else "2"}
    previous = {name: gdal.GetConfigOption(name) for name in options}
    try:
        for name, value in options.items():
            gdal.SetConfigOption(name, value)
        dataset.BuildOverviews("AVERAGE", levels)
    finally:
        for name, value in previous.items():
            gdal.SetConfigOption(name, value)
