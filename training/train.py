"""Train the U-Net on a DEM + manual relief pair (Jenny et al. 2020, §3.3).

    python -m training.train [--config FILE] [--steps N] [--out DIR] [--resume]
                             [--dem DEM --relief RELIEF --train-bbox XMIN YMIN XMAX YMAX --val-bbox ...]
    python -m training.train --smoke --out DIR      # a few steps on a small crop, then export

An "epoch" with random crops is the number of steps whose output tiles would cover the train
region once. The paper shifts the tiling origin every 25 epochs; random crops shift it at
every sample, so that augmentation is always on.
"""
import argparse
import json
import math
import os
import shutil
import sys
import time

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import torch
import torch.nn.functional as F
from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

from relief_shading_plugin.core.errors import ShadingError
from relief_shading_plugin.core.normalise import normalise_elevation
from relief_shading_plugin.core.tiling import TileGeometry
from training.config import ROOT, Config
from training.export import export
from training.model import DETAIL_REACH, DETAIL_SIGMAS, EDGE_SIGMAS, Shader, bandpass, blur, network
from training.prepare import prepare, region_geometry, slope_degrees
from training.validate import Validator


def window_sums(mask, size):
    """sums[r, c] = mask[r:r + size, c:c + size].sum(), by an integral image."""
    s = np.pad(mask.astype(np.int64).cumsum(0).cumsum(1), ((1, 0), (1, 0)))
    return s[size:, size:] - s[:-size, size:] - s[size:, :-size] + s[:-size, :-size]


class Sampler:
    """Random training tiles from one or more pairs, with the paper's augmentations plus transposition.

    `pairs` holds (pair, flat_weight): the loss weight of that pair's flat cells (< 2 degrees).
    A pair is drawn in proportion to its tile positions, so every trained cell counts alike.
    """

    def __init__(self, pairs, geometry, cfg, z_range):
        self.geometry, self.cfg = geometry, cfg
        self.sources = [self._source(pair, flat_weight, z_range) for pair, flat_weight in pairs]
        counts = np.array([len(source["positions"]) for source in self.sources], float)
        self.share = counts / counts.sum()
        # the cartographer's grey for flat land, the target of artificial flat tiles (the relief's own
        # tone, whichever DEM finds the flats)
        tones = np.concatenate([source["flat_tones"] for source in self.sources])
        self.flat_tone = float(np.median(tones)) if len(tones) else None
        self.near_flat = [(i, p) for i, source in enumerate(self.sources) for p in source["near_flat"]]

    def _source(self, pair, flat_weight, z_range):
        n, o, b = self.geometry.input_size, self.geometry.output_size, self.geometry.border
        valid = pair.masks["train"] & ~np.isnan(pair.dem) & ~np.isnan(pair.relief)
        positions = np.argwhere(window_sums(valid, n) == n * n)
        if not len(positions):
            raise ShadingError(f"The train region holds no complete {n} x {n} tile of valid DEM and relief.")
        flat = valid & (slope_degrees(pair.dem, pair.cell_size) < 2)
        learnt_flats = flat_weight > 0
        # near-flat tiles: at least half of the output crop is flat (lakes, plains)
        flat_share = window_sums(flat, o)[positions[:, 0] + b, positions[:, 1] + b] / o ** 2
        return {"elevation": normalise_elevation(pair.filled_dem(), *z_range),
                "target": np.nan_to_num(pair.relief).astype(np.float32),
                "weight": np.where(flat, np.float32(flat_weight), np.float32(1)),
                "positions": positions,
                "near_flat": positions[flat_share >= 0.5] if learnt_flats else positions[:0],
                "flat_tones": pair.relief[flat]}

    def tile(self, rng):
        n = self.geometry.input_size
        u = rng.random()
        shifted = len(self.near_flat) and u < self.cfg.flat_tile_rate + self.cfg.flat_shift_rate
        if self.flat_tone is not None and u < self.cfg.flat_tile_rate:
            x = np.full((n, n), rng.random(), np.float32)
            y = np.full((n, n), self.flat_tone, np.float32)
            w = np.ones((n, n), np.float32)
        else:
            if shifted:
                i, (r, c) = self.near_flat[rng.integers(len(self.near_flat))]
            else:
                i = rng.choice(len(self.sources), p=self.share)
                r, c = self.sources[i]["positions"][rng.integers(len(self.sources[i]["positions"]))]
            source = self.sources[i]
            # the whole tile: the loss band-passes it before cropping
            x, y, w = (source[key][r:r + n, c:c + n] for key in ("elevation", "target", "weight"))
            if shifted:   # the same lake or plain at another elevation
                x = x + np.float32(rng.uniform(-x.min(), 1.0 - x.max()))
        if rng.random() < self.cfg.transpose_rate:   # keeps the light in the upper left
            x, y, w = x.T, y.T, w.T
        return x, y, w

    def batch(self, rng):
        tiles = zip(*(self.tile(rng) for _ in range(self.cfg.batch_size)))
        return tuple(torch.from_numpy(np.stack(t)[:, None].copy()) for t in tiles)


class ShadingLoss:
    """Weighted MSE over the central crop plus `detail_weight` times the weighted MSE of the
    band-passed images there (Gaussian of sigma 1 minus sigma 8 cells, as the yardstick's r_detail).
    Deviation from the paper: plain MSE is ruled by the broad tones and lets the network blur the
    detail that a cartographer draws; the band-pass is taken on the whole tile, so the crop has no
    edge effects. The weights leave out cells whose target is not to be learnt (see Sampler).

    With `energy_weight`, also the squared difference of local band energies (`band_energy`): a
    least-squares fit carries only r times the relief's detail, and this term asks for all of it,
    placed by the terms above."""

    def __init__(self, geometry, detail_weight, energy_weight=0.0):
        self.geometry, self.weight, self.energy_weight = geometry, detail_weight, energy_weight
        if detail_weight and geometry.border < DETAIL_REACH:
            raise ShadingError(f"The detail loss needs a tile border of at least {DETAIL_REACH} cells, "
                               f"not {geometry.border}: make input_size - output_size larger.")

    def __call__(self, prediction, target, weight=None):
        crop = self.geometry.crop
        weight = torch.ones_like(target) if weight is None else weight
        w = crop(weight)
        norm = w.mean().clamp_min(1e-6)
        loss = (w * (crop(prediction) - crop(target)).square()).mean() / norm
        if self.weight:
            o, b = self.geometry.output_size, self.geometry.border - DETAIL_REACH
            detail = bandpass(prediction - target, same=False)[..., b:b + o, b:b + o]
            loss = loss + self.weight * (w * detail.square()).mean() / norm
        if self.energy_weight:
            for sigmas in (DETAIL_SIGMAS, EDGE_SIGMAS):
                gap = crop(band_energy(prediction, sigmas) - band_energy(target, sigmas))
                loss = loss + self.energy_weight * (w * gap.square()).mean() / norm
        return loss


ENERGY_WINDOW = 4   # cells: sigma of the neighbourhood whose band energy is matched


def band_energy(image, sigmas):
    """Local RMS of a band-passed image: how much contrast of that band a neighbourhood holds."""
    return (blur(bandpass(image, sigmas=sigmas).square(), ENERGY_WINDOW) + 1e-6).sqrt()


def fit_detail_mix(model, pairs, z_range):
    """Start the light mix from its least-squares fit: band-passed Lambert shadings against the
    band-passed manual relief on the train regions' slopes (> 5 degrees, as r_detail), all pairs
    together. Gradient steps alone move its few weights too slowly to get there. The band-pass sees
    each train window only, never validation relief."""
    features, targets = [], []
    for pair in pairs:
        rows, cols = pair.window("train")
        z = normalise_elevation(pair.filled_dem()[rows, cols], *z_range)
        with torch.no_grad():
            _, lights = model.slopes_and_lights(torch.from_numpy(z)[None, None])
            lights = bandpass(lights.transpose(0, 1))[:, 0].numpy()
            relief = bandpass(torch.from_numpy(np.nan_to_num(pair.relief[rows, cols]))[None, None].float())[0, 0]
        inner = np.zeros(z.shape, bool)   # beyond the zero padding's reach
        inner[DETAIL_REACH:-DETAIL_REACH, DETAIL_REACH:-DETAIL_REACH] = True
        use = inner & pair.masks["train"][rows, cols] & ~np.isnan(pair.relief[rows, cols]) \
            & (slope_degrees(pair.dem[rows, cols], pair.cell_size) > 5)
        features.append(lights[:, use].T)
        targets.append(relief.numpy()[use])
    # Lambert shadings at one altitude span only three directions (p, q, 1 over |n|): the smallest
    # weights that fit, not huge ones cancelling
    weights, *_ = np.linalg.lstsq(np.concatenate(features).astype(np.float64), np.concatenate(targets), rcond=1e-3)
    with torch.no_grad():
        model.mix.weight.copy_(torch.from_numpy(weights).float().view_as(model.mix.weight))
    return weights


def training_range(pairs):
    """The normalisation range: lowest and highest elevation of the train regions of all pairs
    (never the validation region's), one range for every DEM source."""
    values = np.concatenate([pair.dem[pair.masks["train"] & ~np.isnan(pair.dem)] for pair in pairs])
    return float(values.min()), float(values.max())


def fold_region(cfg, k):
    """Band k (south to north) of the cross-validation region, as a bbox on whole cells."""
    xmin, ymin, xmax, ymax = cfg.cv_region
    edge = lambda i: ymin + round(i * (ymax - ymin) / cfg.folds / cfg.cell_size) * cfg.cell_size
    return (xmin, edge(k), xmax, edge(k + 1))


def box_wkt(box):
    xmin, ymin, xmax, ymax = box
    return f"POLYGON(({xmin} {ymin},{xmax} {ymin},{xmax} {ymax},{xmin} {ymax},{xmin} {ymin}))"


def narrowest(geometry):
    """The shorter side, in CRS units, of a region's bounding box (0 for an empty region)."""
    if geometry.IsEmpty():
        return 0.0
    xmin, xmax, ymin, ymax = geometry.GetEnvelope()
    return min(xmax - xmin, ymax - ymin)


def training_pairs(cfg):
    """(pair, flat_weight) per source and the validators: the yardstick strip of cfg.dem, or with
    `holdout`, the held-out fold of every source that covers it (its tiles then never enter training)."""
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
            pairs.append((pair, source.get("flat_weight", 1.0)))
        elif held_out is not None:   # too little left to train on: this source is only validated on
            pair = prepare(source["dem"], cfg.relief, cfg.cell_size, held_out, held_out, 32)
        else:
            raise ShadingError(f"The train region of {source['dem']} is less than one input tile across.")
        if held_out is not None:
            name = "yardstick strip" if fold is None else f"fold {cfg.holdout}"
            validation[f"{name}, {os.path.basename(source['dem'])}"] = pair
    if not validation:
        raise ShadingError(f"No DEM source covers the validation region (DEM {cfg.dem}, fold {cfg.holdout}).")
    return pairs, validation


def learning_rate(cfg, step):
    if step < cfg.warmup_steps:
        return cfg.lr * (step + 1) / cfg.warmup_steps
    t = (step - cfg.warmup_steps) / max(1, cfg.steps - cfg.warmup_steps)
    return cfg.lr_final + 0.5 * (cfg.lr - cfg.lr_final) * (1 + math.cos(math.pi * t))


def plot_history(history, path):
    fig, ax = plt.subplots(figsize=(6, 3.5))
    loss = np.array(history["loss"])
    k = max(1, len(loss) // 200)
    smooth = loss[: len(loss) // k * k].reshape(-1, k).mean(1)
    ax.plot(np.arange(len(smooth)) * k + k, smooth, label="train loss (central crop)")
    if history["validation"]:
        ax.plot([v["step"] for v in history["validation"]], [v["mse"] for v in history["validation"]], "o-",
                label="validation MSE")
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def recalibrate_batchnorm(unet, sampler, rng, batches=16):
    """BatchNorm statistics measured afresh for (averaged) weights, as SWA's update_bn."""
    for m in unet.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.reset_running_stats()
            m.momentum = None   # a plain mean over the batches
    unet.train()
    with torch.no_grad():
        for _ in range(batches):
            unet(sampler.batch(rng)[0])


def run_network(unet, border):
    def run(batch):
        with torch.no_grad():
            return Shader(unet, border).eval()(torch.from_numpy(batch)).numpy()
    return run


def validate(validators, unet, border):
    """Figures of each validation region, and their mean over the regions."""
    by_region = {name: v.evaluate(v.strip(run_network(unet, border))) for name, v in validators.items()}
    mean = {key: float(np.mean([f[key] for f in by_region.values()])) for key in next(iter(by_region.values()))}
    return {**mean, "by_region": by_region}


def train(cfg, out, resume=False, log=sys.stderr):
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    torch.use_deterministic_algorithms(True, warn_only=True)   # same seed and threads, same model
    rng = np.random.default_rng(cfg.seed)
    os.makedirs(out, exist_ok=True)
    geometry = TileGeometry(cfg.input_size, cfg.output_size)
    pairs, validation_pairs = training_pairs(cfg)
    z_range = training_range([pair for pair, _ in pairs])
    for pair in [pair for pair, _ in pairs] + list(validation_pairs.values()):
        pair.z_range = z_range
    sampler = Sampler(pairs, geometry, cfg, z_range)
    validators = {name: Validator(pair, geometry.border) for name, pair in validation_pairs.items()}
    shading_loss = ShadingLoss(geometry, cfg.detail_weight, cfg.energy_weight)
    trained_cells = sum(pair.masks["train"].sum() for pair, _ in pairs)
    steps_per_epoch = math.ceil(trained_cells / (cfg.output_size ** 2 * cfg.batch_size))
    print(f"{len(pairs)} DEM sources, tile positions {[len(s['positions']) for s in sampler.sources]}, "
          f"{len(sampler.near_flat)} near-flat, flat tone {sampler.flat_tone}, z range {z_range}, "
          f"{steps_per_epoch} steps per epoch, validated on {', '.join(validators)}", file=log)

    model = network(cfg, z_range)
    if getattr(model, "mix", None) is not None:
        if not resume:
            weights = fit_detail_mix(model, [pair for pair, _ in pairs], z_range)
            print(f"light mix fitted on the train regions: {weights.round(3)}", file=log)
        model.mix.requires_grad_(cfg.train_mix)
    # weights only: averaged BatchNorm statistics do not fit averaged weights (r_relief fell to 0.1)
    ema = AveragedModel(model, multi_avg_fn=get_ema_multi_avg_fn(cfg.ema_decay), use_buffers=False)
    optimiser = torch.optim.Adam(model.parameters(), lr=cfg.lr, betas=(0.9, 0.999), eps=1e-8)
    history, start, train_seconds = {"loss": [], "validation": []}, 0, 0.0
    checkpoint_path = os.path.join(out, "checkpoint.pt")
    if resume:
        state = torch.load(checkpoint_path, weights_only=False)
        model.load_state_dict(state["model"])
        ema.load_state_dict(state["ema"])
        optimiser.load_state_dict(state["optimiser"])
        history, start, train_seconds = state["history"], state["step"], state["train_seconds"]
        rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        print(f"resumed at step {start}", file=log)
    seconds_before = train_seconds

    for step in range(start, cfg.steps):
        t0 = time.time()
        model.train()
        for group in optimiser.param_groups:
            group["lr"] = learning_rate(cfg, step)
        x, y, w = sampler.batch(rng)
        loss = shading_loss(model(x), y, w)
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()
        ema.update_parameters(model)
        history["loss"].append(loss.item())
        train_seconds += time.time() - t0
        done = step + 1
        if done % 10 == 0 or done == cfg.steps:
            rate = (done - start) / max(train_seconds - seconds_before, 1e-9)
            left = (cfg.steps - done) / rate
            print(f"step {done}/{cfg.steps} epoch {done // steps_per_epoch} loss {np.mean(history['loss'][-10:]):.5f} "
                  f"lr {learning_rate(cfg, step):.2e} {rate:.2f} steps/s, {left / 60:.1f} min left", file=log, flush=True)
        if done % cfg.validate_every == 0 or done == cfg.steps:
            # its own random numbers: the training tiles do not depend on how often we validate
            recalibrate_batchnorm(ema.module, sampler, np.random.default_rng(done))
            result = {"step": done, **validate(validators, ema.module, geometry.border)}
            history["validation"].append(result)
            first, validator = next(iter(validators.items()))
            rows = {f"{os.path.splitext(name.split(', ')[-1])[0]}@{done}": f for name, f in result["by_region"].items()}
            print(validator.table(rows), file=log, flush=True)
            validator.picture(validator.strip(run_network(ema.module, geometry.border)),
                              os.path.join(out, f"validation_{done:06d}.png"),
                              f"{cfg.name}, step {done}, {first}", cfg.full_attribution)
            plot_history(history, os.path.join(out, "loss.png"))
            torch.save({"model": model.state_dict(), "ema": ema.state_dict(), "ema_model": ema.module.state_dict(),
                        "optimiser": optimiser.state_dict(), "history": history, "step": done,
                        "train_seconds": train_seconds, "rng": rng.bit_generator.state,
                        "torch_rng": torch.get_rng_state(), "config": cfg.to_dict(), "z_range": z_range,
                        "srs_wkt": pairs[0][0].srs_wkt}, checkpoint_path + ".tmp")
            os.replace(checkpoint_path + ".tmp", checkpoint_path)
    summary = {"steps": cfg.steps, "seed": cfg.seed, "threads": cfg.threads, "holdout": cfg.holdout,
               "torch": torch.__version__, "train_seconds": round(train_seconds, 1),
               "steps_per_second": round(cfg.steps / train_seconds, 3) if train_seconds else None,
               "final": history["validation"][-1] if history["validation"] else None,
               "validation": history["validation"],
               "baselines": {name: v.baselines for name, v in validators.items()}}
    with open(os.path.join(out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=1)
    print(json.dumps(summary["final"]), file=log)
    return checkpoint_path


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--config", help="JSON file overriding settings of training/config.py")
    p.add_argument("--steps", type=int)
    p.add_argument("--dem")
    p.add_argument("--relief")
    p.add_argument("--train-bbox", type=float, nargs=4, metavar=("XMIN", "YMIN", "XMAX", "YMAX"))
    p.add_argument("--val-bbox", type=float, nargs=4, metavar=("XMIN", "YMIN", "XMAX", "YMAX"))
    p.add_argument("--cell-size", type=float)
    p.add_argument("--threads", type=int, help="torch threads (1 when another job shares 2 cores)")
    p.add_argument("--seed", type=int)
    p.add_argument("--holdout", type=int, help="cross-validation: leave out this fold and validate on it")
    p.add_argument("--out", help="run folder (default training/runs/NAME)")
    p.add_argument("--export", help="ONNX file to write at the end (default OUT/NAME.onnx)")
    p.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.pt")
    p.add_argument("--smoke", action="store_true", help="a few steps on a small crop with a tiny width")
    args = p.parse_args(argv)
    config = args.config or (os.path.join(ROOT, "training", "configs", "smoke.json") if args.smoke else None)
    sources = [{"dem": args.dem, "train_region": args.train_bbox}] if args.dem and args.train_bbox else None
    if bool(args.dem) != bool(args.train_bbox):
        p.error("--dem and --train-bbox go together: they name one DEM source and its train region")
    cfg = Config.load(config, steps=args.steps, dem=args.dem, relief=args.relief, sources=sources,
                      validation_region=args.val_bbox, cell_size=args.cell_size, threads=args.threads,
                      seed=args.seed, holdout=args.holdout)
    out = args.out or os.path.join(ROOT, "training", "runs", cfg.name)
    try:
        checkpoint = train(cfg, out, args.resume)
        onnx_path = args.export or os.path.join(out, cfg.name + ".onnx")
        export(checkpoint, onnx_path)
    except ShadingError as e:
        sys.exit(f"error: {e}")
    shutil.copy(os.path.join(out, f"validation_{cfg.steps:06d}.png"), os.path.join(out, "validation.png"))
    print(f"exported {onnx_path}", file=sys.stderr)


if __name__ == "__main__":
    main()
