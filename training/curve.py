"""The learning curve of training runs: their validation figures at every validation step, per DEM.

    python -m training.curve RUN [RUN ...] --out PICTURE.png [--labels NAME ...]

A RUN is a run folder; its checkpoint's history is read, so a run still training draws its curve
so far. Each DEM validated on (the fold's or the strip's regions) gets a row of panels, one per
figure, one line per run, and gdaldem -multidirectional of the same cells as a dashed line where
the run's summary names it.
"""
import argparse
import json
import os

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import torch

FIGURES = ("r_relief", "r_detail", "ssim", "detail_energy", "edge_energy")


def history(run):
    """(validation passes, baselines or {}) of a run folder."""
    state = torch.load(os.path.join(run, "checkpoint.pt"), weights_only=False, map_location="cpu")
    summary_path = os.path.join(run, "summary.json")
    baselines = {}
    if os.path.exists(summary_path):
        with open(summary_path) as f:
            baselines = json.load(f)["baselines"]
    return state["history"]["validation"], baselines


def curves(runs, labels):
    """{region: {label: {figure: [(step, value), ...]}}} and {region: multidirectional figures}."""
    by_region, multidirectional = {}, {}
    for run, label in zip(runs, labels):
        passes, baselines = history(run)
        for validation in passes:
            for region, figures in validation["by_region"].items():
                lines = by_region.setdefault(region, {}).setdefault(label, {key: [] for key in FIGURES})
                for key in FIGURES:
                    lines[key].append((validation["step"], figures[key]))
        multidirectional.update({region: b["gdaldem-multidir"] for region, b in baselines.items()})
    return by_region, multidirectional


def draw(by_region, multidirectional, path):
    fig, axes = plt.subplots(len(by_region), len(FIGURES), figsize=(2.6 * len(FIGURES), 2.2 * len(by_region)),
                             squeeze=False)
    for row, (region, runs) in zip(axes, by_region.items()):
        row[0].set_ylabel(region.replace(", ", "\n").replace(" softened", "\nsoftened"), fontsize=7)
        for ax, key in zip(row, FIGURES):
            for label, lines in runs.items():
                steps, values = zip(*lines[key])
                ax.plot(steps, values, "o-", markersize=3, label=label)
            if region in multidirectional:
                ax.axhline(multidirectional[region][key], color="grey", linestyle="--", linewidth=1,
                           label="gdaldem -multidirectional")
            ax.set_title(key, fontsize=8)
            ax.tick_params(labelsize=7)
            ax.set_xlabel("step", fontsize=7)
    axes[0, 0].legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("runs", nargs="+", help="run folders (each with its checkpoint.pt)")
    p.add_argument("--labels", nargs="+", help="a name per run (default: the folders' names)")
    p.add_argument("--out", required=True, help="the PNG to write")
    args = p.parse_args(argv)
    labels = args.labels or [os.path.basename(os.path.normpath(run)) for run in args.runs]
    if len(labels) != len(args.runs):
        p.error(f"--labels names {len(labels)} runs, but {len(args.runs)} are given")
    draw(*curves(args.runs, labels), args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
