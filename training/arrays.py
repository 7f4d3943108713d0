"""All a training run reads, in one .npz file, so that a machine with torch but no GDAL trains too.

    python -m training.arrays OUT.npz [--config FILE]              # where GDAL reads the GeoTIFFs
    python -m training.train --arrays OUT.npz [--config FILE] ...  # anywhere torch is

The file holds training/regions.py's prepared data of a configuration: its pairs on the training grid
(DEM, relief, masks, geotransform, CRS, z range), the validation pairs (the softened copies among
them), gdaldem's hillshades of each validation strip, and the data settings it was made for, under
which alone it is read. Arrays in numpy's format, and one JSON string that names them.
"""
import argparse
import json
import os

import numpy as np

from relief_shading_plugin.core.errors import ShadingError
from training.config import ROOT, Config
from training.degrade import Softening
from training.pairs import Pair, PreparedData, TrainingSource

# the settings training/regions.py reads: other values, other arrays
DATA_SETTINGS = ("relief", "sources", "dem", "softened_validation", "softening", "validation_region", "folds",
                 "holdout", "cv_region", "cell_size", "input_size")


def data_settings(cfg):
    """The data settings of `cfg` as JSON values, files named from the repository root (the file travels)."""
    values = {key: getattr(cfg, key) for key in DATA_SETTINGS}
    relative = lambda path: os.path.relpath(path, ROOT)
    values.update(relief=relative(cfg.relief), dem=relative(cfg.dem),
                  sources=[{**source, "dem": relative(source["dem"])} for source in cfg.sources])
    return json.loads(json.dumps(values))   # tuples as lists, as they come back from the file


def write_arrays(path, cfg, data):
    """`data` (a PreparedData of `cfg`) into the .npz file `path`; a pair both trained and validated on once."""
    pairs = list({id(pair): pair for pair in [s.pair for s in data.sources] + list(data.validation.values())}.values())
    number = {id(pair): i for i, pair in enumerate(pairs)}
    index = {"settings": data_settings(cfg), "pairs": [], "validation": [],
             "sources": [{"pair": number[id(s.pair)], "flat_weight": s.flat_weight, "softened": s.softening is not None}
                         for s in data.sources]}
    arrays = {}
    for i, pair in enumerate(pairs):
        arrays.update({f"pair{i}/dem": pair.dem, f"pair{i}/relief": pair.relief,
                       **{f"pair{i}/mask/{name}": mask for name, mask in pair.masks.items()}})
        index["pairs"].append({"geotransform": pair.geotransform, "srs_wkt": pair.srs_wkt, "crs": pair.crs,
                               "z_range": pair.z_range, "masks": list(pair.masks)})
    for j, (name, pair) in enumerate(data.validation.items()):
        index["validation"].append({"name": name, "pair": number[id(pair)], "hillshades": list(data.hillshades[name])})
        arrays.update({f"validation{j}/{baseline}": shading for baseline, shading in data.hillshades[name].items()})
    with open(path + ".tmp", "wb") as f:
        np.savez_compressed(f, index=json.dumps(index), **arrays)
    os.replace(path + ".tmp", path)   # an interrupted write leaves no half file to train from


def read_arrays(path, cfg):
    """The PreparedData of `cfg` from the .npz file `path`, which must have been made for its data settings."""
    remake = f"make it where GDAL is installed: python -m training.arrays {path} [--config FILE]"
    if not os.path.isfile(path):
        raise ShadingError(f"The arrays file {path} does not exist; {remake}.")
    with np.load(path, allow_pickle=False) as npz:
        index = json.loads(str(npz["index"]))
        wanted = data_settings(cfg)
        differing = [key for key in DATA_SETTINGS if index["settings"].get(key) != wanted[key]]
        if differing:
            raise ShadingError(f"The arrays file {path} was made for other data settings ({', '.join(differing)}) "
                               f"than this run's; {remake}.")
        pairs = [Pair(npz[f"pair{i}/dem"], npz[f"pair{i}/relief"],
                      {name: npz[f"pair{i}/mask/{name}"] for name in p["masks"]},
                      tuple(p["geotransform"]), p["srs_wkt"], p["crs"], tuple(p["z_range"]))
                 for i, p in enumerate(index["pairs"])]
        hillshades = {v["name"]: {baseline: npz[f"validation{j}/{baseline}"] for baseline in v["hillshades"]}
                      for j, v in enumerate(index["validation"])}
    sources = [TrainingSource(pairs[s["pair"]], s["flat_weight"], Softening(**cfg.softening) if s["softened"] else None)
               for s in index["sources"]]
    return PreparedData(sources, {v["name"]: pairs[v["pair"]] for v in index["validation"]}, hillshades)


def training_data(cfg, arrays=None):
    """What a run of `cfg` reads: from the arrays file `arrays`, or else from its GeoTIFFs."""
    if arrays:
        return read_arrays(arrays, cfg)
    from training.regions import prepared_data   # GDAL, which the arrays path never imports
    return prepared_data(cfg)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("out", help="the .npz file to write")
    p.add_argument("--config", help="JSON file overriding settings of training/config.py")
    args = p.parse_args(argv)
    cfg = Config.load(args.config)
    try:
        write_arrays(args.out, cfg, training_data(cfg))
    except ShadingError as e:
        raise SystemExit(f"error: {e}")
    print(f"wrote {args.out} ({os.path.getsize(args.out) / 1e6:.1f} MB)")


if __name__ == "__main__":
    main()
