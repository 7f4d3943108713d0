"""The unit of a DEM's elevations, which the network, the K range and water levels take in metres:
what the DEM says (its band's unit, else the unit of its vertical CRS) or Z_FACTOR, as the metres one
of its values stands for. A run converts the DEM where it reads it (plan.py, the source)."""
import re
from dataclasses import dataclass

from .errors import ShadingError
from .grid import spatial_reference
from .parameters import named, parameter_named

US_SURVEY_FOOT = 1200 / 3937   # metres, by its definition
# each unit a band may name, by its spellings: lowercase, dots dropped, other signs as spaces
UNITS = (
    ("metres", 1.0, ("m", "metre", "metres", "meter", "meters")),
    ("US survey feet", US_SURVEY_FOOT,
     ("ftus", "usft", "us ft", "ft us", "us foot", "us feet", "foot us", "feet us", "survey foot", "survey feet",
      "us survey foot", "us survey feet", "us survey ft")),
    ("feet", 0.3048, ("ft", "foot", "feet", "international foot", "international feet", "intl foot", "intl ft",
                      "foot international", "ft intl")),
    ("decimetres", 0.1, ("dm", "decimetre", "decimetres", "decimeter", "decimeters")),
    ("centimetres", 0.01, ("cm", "centimetre", "centimetres", "centimeter", "centimeters")),
    ("millimetres", 0.001, ("mm", "millimetre", "millimetres", "millimeter", "millimeters")),
)
_BY_SPELLING = {spelling: (words, metres) for words, metres, spellings in UNITS for spelling in spellings}


@dataclass(frozen=True)
class ElevationUnit:
    """`metres`: what one of the DEM's values stands for; `said`: the log's words for how it was found."""
    metres: float = 1.0
    said: str = ""

    def in_metres(self, scanned, report):
        """The scan (lowest, highest, nodata cells; raster_io.scan_area) of the DEM's values in metres; where
        they were not, `report` (public.Report) says how they were converted."""
        z_min, z_max, missing = scanned
        if self.metres != 1:
            report.info(f"{self.said}: {z_min * self.metres:.5g} to {z_max * self.metres:.5g} m.")
        return z_min * self.metres, z_max * self.metres, missing


def unit_named(text):
    """(the unit's words, metres it makes) of a unit as a band may write it, generously ("ftUS", "US survey
    foot", "metres above sea level": the longest start of it that names a unit), or None."""
    words = re.sub(r"[^a-z0-9]+", " ", text.lower().replace(".", "")).split()
    for length in range(len(words), 0, -1):
        known = _BY_SPELLING.get(" ".join(words[:length]))
        if known:
            return known
    return None


def _declared(dataset, band):
    """(unit, where the DEM says it, metres it makes or None where the unit is unknown) that the DEM
    declares, its band first; None where it declares none."""
    unit = dataset.GetRasterBand(band).GetUnitType().strip()
    if unit:
        known = unit_named(unit)
        return (known[0] if known else unit), f"band unit '{unit}'", known and known[1]
    srs = spatial_reference(dataset)
    if srs is not None and srs.IsVertical():   # a vertical CRS alone, or a compound CRS's vertical part
        metres = srs.GetTargetLinearUnits("VERT_CS")
        name = srs.GetAttrValue("VERT_CS|UNIT") or f"units of {metres:g} m"
        return (unit_named(name) or (name,))[0], f"the vertical CRS's unit '{name}'", metres
    return None


def check_z_factor(z_factor):
    low, high = parameter_named("z_factor").minimum, parameter_named("z_factor").maximum
    if not low <= z_factor <= high:
        raise ShadingError(f"{named('z_factor')} must lie between {low:g} and {high:g}, not {z_factor}: the metres "
                           "that one unit of the DEM's elevations makes (0.3048 for feet).")


def elevation_unit(dataset, band, z_factor):
    """The ElevationUnit of band `band` of `dataset`: Z_FACTOR where it is not 1, in place of any unit the
    DEM declares (so that it also corrects a wrong one), else the unit the DEM declares, else metres. A
    unit it declares that is not known here ends the run. Factors are kept to GDAL's 6 digits, which the
    VRT that converts the DEM holds, so that its scan and its cells agree."""
    declared = _declared(dataset, band)
    if z_factor != 1:
        instead = f" (in place of its {declared[1]})" if declared else ""
        return ElevationUnit(float(f"{z_factor:g}"), f"Elevations times {named('z_factor')} {z_factor:g}{instead}, "
                                                    "taken as metres")
    if declared is None:
        return ElevationUnit()
    words, where, metres = declared
    if not metres:
        raise ShadingError(f"The DEM gives its elevations in '{words}', a unit the shading does not know: set the "
                           "band's unit to m, ft or ftUS (e.g. gdal_edit.py -units ftUS DEM.tif), or give "
                           f"{named('z_factor')}, the metres that one of its units makes (0.3048 for feet).")
    if metres == 1:
        return ElevationUnit()
    return ElevationUnit(float(f"{metres:g}"), f"Elevations in {words} ({where}), converted to metres")
