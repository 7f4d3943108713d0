"""Cross-validation inside the training region: choose by figures the yardstick strip never saw.

    python -m training.crossval [--config FILE] [--steps N] [--seeds 1 2 3] [--out DIR]

Trains the configuration once per fold (a band of the west region, south to north, left out by
whole input tiles) and seed, validating on the fold every `validate_every` steps, then prints
and writes (OUT/crossval.json) the figures at each validation step averaged over the folds, with
their spread over seeds. A finished run (its summary.json) is not trained again, so an
interrupted cross-validation resumes where it stopped.
"""
import argparse
import json
import os
import sys

import numpy as np

from training.config import ROOT, Config
from training.train import train

KEYS = ("r_relief", "r_detail", "flat_std", "ssim", "detail_energy", "edge_energy")


def run_folds(cfg, seeds, out, log=sys.stderr):
    """{seed: [summary of fold 0, fold 1, ...]}"""
    summaries = {}
    for seed in seeds:
        for fold in range(cfg.folds):
            run = os.path.join(out, f"seed{seed}", f"fold{fold}")
            done = os.path.join(run, "summary.json")
            if not os.path.exists(done):
                fold_cfg = Config(**{**cfg.to_dict(), "seed": seed, "holdout": fold})
                train(fold_cfg, run, resume=os.path.exists(os.path.join(run, "checkpoint.pt")), log=log)
            with open(done) as f:
                summaries.setdefault(seed, []).append(json.load(f))
    return summaries


def fold_figures(fold, i, dem=None):
    """A fold's figures at validation i, averaged over its regions (or of the region read from `dem` alone,
    e.g. "dem_dhm25_25m.tif softened to 50 m"), and their lead over gdaldem -multidirectional on the same
    cells (folds differ in terrain, so the lead compares across them and with the yardstick strip)."""
    regions = {name: f for name, f in fold["validation"][i]["by_region"].items()
               if dem is None or name.split(", ", 1)[1] == dem}
    figures = {key: np.mean([f[key] for f in regions.values()]) for key in KEYS}
    figures.update({f"lead {key}": np.mean([f[key] - fold["baselines"][name]["gdaldem-multidir"][key]
                                            for name, f in regions.items()]) for key in KEYS})
    return figures


def aggregate(summaries, dem=None):
    """Per validation step: the mean over folds of each figure, then mean and spread over seeds. A fold
    that no region of `dem` covers is left out of that DEM's means."""
    steps = [v["step"] for v in next(iter(summaries.values()))[0]["validation"]]
    covers = lambda fold: dem is None or any(name.split(", ", 1)[1] == dem for name in fold["baselines"])
    table = {}
    for i, step in enumerate(steps):
        per_fold = [[fold_figures(fold, i, dem) for fold in folds if covers(fold)] for folds in summaries.values()]
        per_seed = {key: [np.mean([f[key] for f in folds]) for folds in per_fold] for key in per_fold[0][0]}
        table[step] = {key: {"mean": float(np.mean(v)), "min": float(np.min(v)), "max": float(np.max(v))}
                       for key, v in per_seed.items()}
    return table


def validated_dems(summaries):
    """The DEMs validated on, as the regions name them, in the order of the first fold that has each."""
    names = [name.split(", ", 1)[1] for folds in summaries.values() for fold in folds for name in fold["baselines"]]
    return list(dict.fromkeys(names))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--config", help="JSON file overriding settings of training/config.py")
    p.add_argument("--steps", type=int)
    p.add_argument("--threads", type=int)
    p.add_argument("--seeds", type=int, nargs="+", default=[1])
    p.add_argument("--out", default=os.path.join(ROOT, "training", "runs", "crossval"))
    args = p.parse_args(argv)
    cfg = Config.load(args.config, steps=args.steps, threads=args.threads)
    summaries = run_folds(cfg, args.seeds, args.out)
    tables = {"all DEMs": aggregate(summaries), **{dem: aggregate(summaries, dem) for dem in validated_dems(summaries)}}
    print(f"cross-validated over {cfg.folds} folds and seeds {args.seeds} (mean over folds; over seeds "
          "mean [min, max])")
    for dem, table in tables.items():
        for step, figures in table.items():
            print(f"{dem}, step {step:5d}  " + "  ".join(f"{key} {f['mean']:.3f} [{f['min']:.3f}, {f['max']:.3f}]"
                                                        for key, f in figures.items()))
    with open(os.path.join(args.out, "crossval.json"), "w") as f:
        json.dump({"config": cfg.to_dict(), "seeds": args.seeds, "by_step": tables["all DEMs"], "by_dem": tables},
                  f, indent=1)


if __name__ == "__main__":
    main()
