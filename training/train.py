"""Train the U-Net on a DEM + manual relief pair (Jenny et al. 2020, §3.3).

    python -m training.train [--config FILE] [--steps N] [--out DIR] [--resume]
                             [--dem DEM --relief RELIEF --train-bbox XMIN YMIN XMAX YMAX --val-bbox ...]
                             [--arrays FILE] [--device cuda [--bf16]]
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
from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

from relief_shading_plugin.core.errors import ShadingError
from relief_shading_plugin.core.normalise import normalise_elevation
from relief_shading_plugin.core.tiling import TileGeometry
from training.arrays import training_data
from training.config import ROOT, Config
from training.export import export
from training.loss import ShadingLoss
from training.bands import DETAIL_REACH, bandpass
from training.model import Shader, network
from training.pairs import slope_degrees, training_range
from training.sampling import Sampler
from training.validate import Validator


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
    device = next(unet.parameters()).device
    def run(batch):
        with torch.no_grad():
            return Shader(unet, border).eval()(torch.from_numpy(batch).to(device)).cpu().numpy()
    return run


def validate(validators, unet, border):
    """Figures of each validation region, and their mean over the regions."""
    by_region = {name: v.evaluate(v.strip(run_network(unet, border))) for name, v in validators.items()}
    mean = {key: float(np.mean([f[key] for f in by_region.values()])) for key in next(iter(by_region.values()))}
    return {**mean, "by_region": by_region}


def data(cfg, geometry, log, arrays, device):
    """The sampler of training tiles (on `device`), the validators and the normalisation range of a
    configuration, read from the arrays file `arrays` or else from its GeoTIFFs."""
    sources, validation_pairs, hillshades = training_data(cfg, arrays)
    z_range = training_range([source.pair for source in sources])
    for pair in [source.pair for source in sources] + list(validation_pairs.values()):
        pair.z_range = z_range
    sampler = Sampler(sources, geometry, cfg, z_range, device)
    validators = {name: Validator(pair, geometry.border, hillshades[name]) for name, pair in validation_pairs.items()}
    trained_cells = sum(source.pair.masks["train"].sum() for source in sources)
    steps_per_epoch = math.ceil(trained_cells / (cfg.output_size ** 2 * cfg.batch_size))
    print(f"{len(sources)} DEM sources, tile positions {[len(s['positions']) for s in sampler.sources]}, "
          f"softened {[s.softening is not None for s in sources]}, {len(sampler.near_flat)} near-flat, "
          f"flat tone {sampler.flat_tone}, z range {z_range}, {steps_per_epoch} steps per epoch, "
          f"validated on {', '.join(validators)}", file=log)
    return sampler, validators, z_range, steps_per_epoch, [source.pair for source in sources]


def save_checkpoint(path, state):
    torch.save(state, path + ".tmp")
    os.replace(path + ".tmp", path)   # an interrupted save leaves the last checkpoint whole


def validation_pass(done, cfg, out, ema, sampler, validators, border, history, log):
    """Figures, a picture of the first validation region and the loss curve, at step `done`."""
    # its own random numbers: the training tiles do not depend on how often we validate
    recalibrate_batchnorm(ema.module, sampler, np.random.default_rng(done))
    result = {"step": done, **validate(validators, ema.module, border)}
    history["validation"].append(result)
    first, validator = next(iter(validators.items()))
    rows = {f"{name.split(', ')[-1]}@{done}": f for name, f in result["by_region"].items()}
    print(validator.table(rows), file=log, flush=True)
    validator.picture(validator.strip(run_network(ema.module, border)), os.path.join(out, f"validation_{done:06d}.png"),
                      f"{cfg.name}, step {done}, {first}", cfg.full_attribution)
    plot_history(history, os.path.join(out, "loss.png"))


def training_device(name):
    """The torch device `name` ("cpu" or "cuda"); on a GPU with TF32 convolutions and matrix products."""
    if name == "cuda" and not torch.cuda.is_available():
        raise ShadingError(f"--device cuda needs a CUDA GPU, and torch {torch.__version__} finds none here "
                           "(torch.cuda.is_available() is false); train on the CPU with --device cpu.")
    if name == "cuda":
        os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")   # deterministic cuBLAS, before it starts
        torch.backends.cuda.matmul.allow_tf32 = torch.backends.cudnn.allow_tf32 = True
    return torch.device(name)


def train(cfg, out, resume=False, log=sys.stderr, arrays=None, device="cpu", bf16=False):
    """Train `cfg` into the run folder `out`, from the arrays file `arrays` or else from the GeoTIFFs;
    `bf16`: the network's forward pass autocast to bfloat16 (its loss stays float32)."""
    device = training_device(device)
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    torch.use_deterministic_algorithms(True, warn_only=True)   # same seed and threads, same model
    rng = np.random.default_rng(cfg.seed)
    os.makedirs(out, exist_ok=True)
    geometry = TileGeometry(cfg.input_size, cfg.output_size)
    sampler, validators, z_range, steps_per_epoch, pairs = data(cfg, geometry, log, arrays, device)
    shading_loss = ShadingLoss(geometry, cfg.detail_weight, cfg.energy_weight, cfg.loss_norm)

    model = network(cfg, z_range)
    if getattr(model, "mix", None) is not None:
        if not resume:
            weights = fit_detail_mix(model, pairs, z_range)
            print(f"light mix fitted on the train regions: {weights.round(3)}", file=log)
        model.mix.requires_grad_(cfg.train_mix)
    model.to(device)
    # weights only: averaged BatchNorm statistics do not fit averaged weights (r_relief fell to 0.1)
    ema = AveragedModel(model, multi_avg_fn=get_ema_multi_avg_fn(cfg.ema_decay), use_buffers=False)
    optimiser = torch.optim.AdamW(model.parameters(), lr=cfg.lr, betas=(0.9, 0.999), eps=1e-8,
                                  weight_decay=cfg.weight_decay)
    history, start, train_seconds = {"loss": [], "validation": []}, 0, 0.0
    checkpoint_path = os.path.join(out, "checkpoint.pt")
    if resume:
        state = torch.load(checkpoint_path, weights_only=False, map_location=device)
        model.load_state_dict(state["model"])
        ema.load_state_dict(state["ema"])
        optimiser.load_state_dict(state["optimiser"])
        history, start, train_seconds = state["history"], state["step"], state["train_seconds"]
        rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        print(f"resumed at step {start}", file=log)
    seconds_before, losses = train_seconds, []

    for step in range(start, cfg.steps):
        t0 = time.time()
        model.train()
        for group in optimiser.param_groups:
            group["lr"] = learning_rate(cfg, step)
        x, y, w = sampler.batch(rng)
        with torch.autocast(device.type, torch.bfloat16, enabled=bf16):
            shading = model(x)
        loss = shading_loss(shading.float(), y, w)
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()
        ema.update_parameters(model)
        losses.append(loss.detach())
        done = step + 1
        logged, validated = done % 10 == 0 or done == cfg.steps, done % cfg.validate_every == 0 or done == cfg.steps
        if logged or validated:   # read back only then: a GPU runs steps ahead of this loop
            history["loss"] += torch.stack(losses).tolist()
            losses.clear()
        train_seconds += time.time() - t0
        if logged:
            rate = (done - start) / max(train_seconds - seconds_before, 1e-9)
            left = (cfg.steps - done) / rate
            print(f"step {done}/{cfg.steps} epoch {done // steps_per_epoch} loss {np.mean(history['loss'][-10:]):.5f} "
                  f"lr {learning_rate(cfg, step):.2e} {rate:.2f} steps/s, {left / 60:.1f} min left", file=log, flush=True)
        if validated:
            validation_pass(done, cfg, out, ema, sampler, validators, geometry.border, history, log)
            save_checkpoint(checkpoint_path, {
                "model": model.state_dict(), "ema": ema.state_dict(), "ema_model": ema.module.state_dict(),
                "optimiser": optimiser.state_dict(), "history": history, "step": done, "train_seconds": train_seconds,
                "rng": rng.bit_generator.state, "torch_rng": torch.get_rng_state(), "config": cfg.to_dict(),
                "z_range": z_range, "srs_wkt": pairs[0].srs_wkt, "crs": pairs[0].crs})
    summary = {"steps": cfg.steps, "seed": cfg.seed, "threads": cfg.threads, "holdout": cfg.holdout,
               "torch": torch.__version__, "bf16": bf16, "train_seconds": round(train_seconds, 1),
               "device": torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu",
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
    p.add_argument("--arrays", help="train from this file of training/arrays.py (no GDAL needed), not the GeoTIFFs")
    p.add_argument("--device", choices=("cpu", "cuda"), default="cpu", help="where to train (default: cpu)")
    p.add_argument("--bf16", action="store_true", help="autocast the forward pass to bfloat16 (the loss stays float32)")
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
        checkpoint = train(cfg, out, args.resume, arrays=args.arrays, device=args.device, bf16=args.bf16)
        onnx_path = args.export or os.path.join(out, cfg.name + ".onnx")
        export(checkpoint, onnx_path)
    except ShadingError as e:
        sys.exit(f"error: {e}")
    shutil.copy(os.path.join(out, f"validation_{cfg.steps:06d}.png"), os.path.join(out, "validation.png"))
    print(f"exported {onnx_path}", file=sys.stderr)


if __name__ == "__main__":
    main()
