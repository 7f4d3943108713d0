"""Where a run learns and where it is validated: the train regions of each DEM source, the yardstick
strip or a held-out fold of the cross-validation, read from the GeoTIFFs (GDAL)."""
import os

from relief_shading_plugin.core.errors import ShadingError
from training.degrade import Softening
from training.pairs import PreparedData, TrainingSource
from training.prepare import gdaldem_hillshades, prepare, region_geometry, softened_copy


def fold_region(cfg, k):
    """Band k (south to north) of the cross-validation region, as a bbox on whole cells."""
    xmin, ymin, xmax, ymax = cfg.cv_region
    edge = lambda i: ymin + round(i * (ymax - ymin) / cfg.folds / cfg.cell_size) * cfg.cell_size
    return (xmin, edge(k), xmax, edge(k + 1))


def narrowest(geometry):
    """The shorter side, in CRS units, of a region's bounding box (0 for an empty region)."""
    if geometry.IsEmpty():
        return 0.0
    xmin, xmax, ymin, ymax = geometry.GetEnvelope()
    return min(xmax - xmin, ymax - ymin)


def training_pairs(cfg):
    """A TrainingSource per DEM source and the validation pairs: the yardstick strip of cfg.dem, or with
    `holdout`, the held-out fold of every source that covers it (its tiles then never enter training).
    cfg.dem, the crisp DEM, is also validated on softened to each of `softened_validation` metres and,
    with `softening`, learnt from softened at random too."""
    fold = None if cfg.holdout is None else region_geometry(fold_region(cfg, cfg.holdout))
    pairs, validation = [], {}
    for source in cfg.sources:
        train_region = region_geometry(source["train_region"])
        if fold is None:
            held_out = region_geometry(cfg.validation_region) if source["dem"] == cfg.dem else None
        else:
            held_out, train_region = train_region.Intersection(fold), train_region.Difference(fold)
            if narrowest(held_out) < 32 * cfg.cell_size:
                held_out = None
        held_out = held_out.ExportToWkt() if held_out is not None else None
        if narrowest(train_region) >= cfg.input_size * cfg.cell_size:
            pair = prepare(source["dem"], cfg.relief, cfg.cell_size, train_region.ExportToWkt(), held_out,
                           cfg.input_size)
            crisp = source["dem"] == cfg.dem and cfg.softening is not None
            pairs.append(TrainingSource(pair, source.get("flat_weight", 1.0), Softening(**cfg.softening) if crisp else None))
        elif held_out is not None:   # too little left to train on: this source is only validated on
            pair = prepare(source["dem"], cfg.relief, cfg.cell_size, held_out, held_out, 32)
        else:
            raise ShadingError(f"The train region of {source['dem']} is less than one input tile across.")
        if held_out is not None:
            name = f"{'yardstick strip' if fold is None else f'fold {cfg.holdout}'}, {os.path.basename(source['dem'])}"
            validation[name] = pair
            for metres in cfg.softened_validation if source["dem"] == cfg.dem else ():
                soft = softened_copy(source["dem"], metres, f"/vsimem/softened_{metres}m_{os.path.basename(source['dem'])}")
                validation[f"{name} softened to {metres} m"] = prepare(soft, cfg.relief, cfg.cell_size, held_out,
                                                                       held_out, 32)
    if not validation:
        raise ShadingError(f"No DEM source covers the validation region (DEM {cfg.dem}, fold {cfg.holdout}).")
    return pairs, validation


def prepared_data(cfg):
    """All a run of `cfg` reads, from its GeoTIFFs: what training/arrays.py writes into one file."""
    sources, validation = training_pairs(cfg)
    return PreparedData(sources, validation, {name: gdaldem_hillshades(pair) for name, pair in validation.items()})
