"""The cartographer's tone controls, applied to the network's shading cell by cell.

Each control is a pure function of a cell's shading, its elevation and its slope, with figures
fixed once for the whole raster (the elevation range, the network's tone of flat land): so a cell
comes out the same whichever window or tile it is shaded in. They pivot on the tone the network
gives flat land at the cell's elevation, so that lakes and plains keep their even grey.
"""
import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from .errors import ShadingError
from .normalise import normalise_elevation
from .parameters import group, named
from .slope import horn_gradients, lambert

# relative elevations at which the network's tone of flat land is measured (interpolated between)
FLAT_LEVELS = tuple(np.linspace(0.0, 1.0, 11))
# lowland detail: full strength on slopes up to GENTLE degrees, none from STEEP on; the analytic
# shading sees those slopes DETAIL_EXAGGERATION times steeper, so that landforms of a metre or two show
GENTLE, STEEP = 2.0, 10.0
DETAIL_EXAGGERATION = 4.0
DETAIL_ALTITUDE = 45.0
CHUNK_CELLS = 2 ** 16   # cells toned at a time: a chunk's arrays stay in the CPU's cache from pass to pass

# the controls' ranges, and the values that leave the network's shading as it is (the parameter table's)
LIMITS = {control.name: (control.minimum, control.maximum) for control in group("tone")}
NEUTRAL = {control.name: control.shown for control in group("tone")}


def check_controls(options):
    """Refuse a control outside its range, naming the parameter and the range."""
    for name, (low, high) in LIMITS.items():
        value = getattr(options, name)
        if value is not None and not (low <= value <= high):
            raise ShadingError(f"{named(name)} must lie between {low:g} and {high:g}, not {value:g}; leave it "
                               f"empty (or {NEUTRAL[name]:g}) for the network's own tones.")


def flat_tones(model, levels=FLAT_LEVELS):
    """The network's shading of perfectly flat land at each relative elevation of `levels`, on one core
    where the model shades tiles side by side (the same cells as on all of them)."""
    size = model.info.tiles.input_size
    return tuple(float(np.median(model.run(np.full((1, 1, size, size), level, np.float32), side_by_side=True)))
                 for level in levels)


def _chosen(options):
    """{control: value} of the tone controls that `options` set to change the shading."""
    return {name: getattr(options, name) for name in NEUTRAL if getattr(options, name) not in (None, NEUTRAL[name])}


def flat_tones_meanwhile(model, options):
    """flat_tones(model) shaded on one core while the run is planned on another (its DEM scanned), as a
    future; None where the run tones nothing (no control set, no water)."""
    if not _chosen(options) and options.water is None:
        return None
    pool = ThreadPoolExecutor(max_workers=1)
    try:
        return pool.submit(flat_tones, model)
    finally:
        pool.shutdown(wait=False)


def clip_unit(x):
    """x clipped to 0-1 in place (numpy's clip is several times slower than these two passes)."""
    np.maximum(x, 0.0, out=x)
    return np.minimum(x, 1.0, out=x)


def smoothstep(x, low, high):
    """The smoothstep of x between low and high, computed in x's place."""
    t = x
    t -= low
    t *= 1 / (high - low)
    clip_unit(t)
    step = t * t
    t *= -2
    t += 3
    step *= t   # t * t * (3 - 2 t)
    return step


@dataclass(frozen=True)
class Tone:
    """The controls of a run and the figures of the whole raster they use: plain values that travel."""
    z_range: tuple
    k_range: tuple
    azimuth: float
    cell_m: float
    flat: tuple                    # flat_tones at FLAT_LEVELS
    aerial_perspective: float = NEUTRAL["aerial_perspective"]
    contrast: float = NEUTRAL["contrast"]
    brightness: float = NEUTRAL["brightness"]
    flat_detail: float = NEUTRAL["flat_detail"]

    @classmethod
    def of(cls, options, flat, z_range, k_range, azimuth, cell_m, needed=False):
        """The run's controls; None where all are empty or neutral (the shading is left as it is) and
        the tone is not `needed` (water takes the tone of flat land). `flat`: flat_tones_meanwhile's."""
        chosen = _chosen(options)
        if not chosen and not needed:
            return None
        return cls(z_range, k_range, azimuth, cell_m, flat.result(), **chosen)

    def flat_tone(self, z):
        """The network's tone of flat land at elevations z."""
        k = normalise_elevation(z, *self.z_range, *self.k_range)
        return np.interp(k, FLAT_LEVELS, self.flat).astype(np.float32)

    def water_tone(self, z):
        """The even tone of water at level z: flat land's, through the brightness curve."""
        return self.curve(self.flat_tone(z))

    def apply(self, shading, z):
        """The shading of a block with the controls applied; `z` holds its elevations with one cell
        more on every side (for slopes). In float32, in place where it can, in chunks of rows: a control
        costs what its arithmetic costs (float64 would move no cell by a grey level)."""
        toned = np.array(shading, np.float32)
        rows = max(1, CHUNK_CELLS // max(1, toned.shape[1]))
        for top in range(0, toned.shape[0], rows):
            self._tone(toned[top:top + rows], z[top:top + rows + 2])
        return toned

    def _tone(self, shading, z):
        """The controls applied to the float32 `shading` in place; `z` as apply's."""
        inner = z[1:-1, 1:-1]
        if self.flat_detail:
            shading += self.lowland_detail(z)
        if self.aerial_perspective or self.contrast != 1.0:
            flat = self.flat_tone(inner)
            gain = np.float32(self.contrast)
            if self.aerial_perspective:
                z_min, z_max = self.z_range
                if z_max > z_min:   # 2 ** (amount * (2 height - 1)), height 0-1 over the elevation range
                    height = inner.astype(np.float32)
                    height -= np.float32(z_min)
                    height *= np.float32(1 / (z_max - z_min))
                    clip_unit(height)
                    height *= np.float32(2 * self.aerial_perspective)
                    height -= np.float32(self.aerial_perspective)
                    gain = np.exp2(height, out=height)
                    gain *= np.float32(self.contrast)
            shading -= flat
            shading *= gain
            shading += flat
        self.curve(shading)

    def curve(self, shading):
        """Brightness: a power curve that keeps black and white, on the float32 `shading` in place
        (clipped to 0-1), which it returns."""
        clip_unit(shading)
        if self.brightness:
            shading **= np.float32(2.0 ** -self.brightness)
        return shading

    def lowland_detail(self, z):
        """Analytic shading's departure from its tone of flat land, on gentle slopes only (in float32:
        a tenth of a millimetre of elevation is plenty for a slope)."""
        p, q = horn_gradients(z.astype(np.float32), np.float32(self.cell_m))
        rise = np.hypot(p, q)   # tan(slope): the fade's bounds as tangents spare an arctan per cell
        fade = smoothstep(rise, math.tan(math.radians(GENTLE)), math.tan(math.radians(STEEP)))
        p *= np.float32(DETAIL_EXAGGERATION)
        q *= np.float32(DETAIL_EXAGGERATION)
        detail = lambert(p, q, self.azimuth, DETAIL_ALTITUDE)
        detail -= np.float32(math.sin(math.radians(DETAIL_ALTITUDE)))
        fade -= 1
        fade *= np.float32(-self.flat_detail)   # the weight: flat_detail * (1 - fade)
        detail *= fade
        return detail
