"""Where a run's time goes: the network per operator (onnxruntime's profiler) and a run per stage.

    python scripts/profile_speed.py [--tiles 960 1280] [--model-file PATH] [--against PATH] [--size 5000]
                                    [--threads 1] [--no-run]

1. The network on one tile of each size (real terrain from the bench DEM), on `threads`, with
   onnxruntime's profiler: the full-resolution part (slope features, lights, the light mix and
   its blur: tensors as large as the tile) and the U-Net (on 2 x 2 cells and coarser), each split
   as in the README's table, and the costliest nodes; with --against, a second graph (such as the
   network as exported: git show 600aa2d:models/neural_swisstopo_smr100.onnx) alternated run by run.
2. shade_dem on the bench DEM (scripts/bench.py's, SIZE x SIZE) with the defaults and with the four
   tone controls: the CPU seconds of each stage, summed over the threads that run it (tiles run
   side by side), beside the run's wall time.
"""
import argparse
import collections
import functools
import json
import os
import sys
import tempfile
import time

import numpy as np
from osgeo import gdal

from bench import OUT, TONES, bench_dem
from qgis_run import ROOT

sys.path.insert(0, ROOT)
from relief_shading_plugin.core import ShadeOptions, shade_dem  # noqa: E402
import relief_shading_plugin.core.public as public  # noqa: E402
from relief_shading_plugin.core import model, window_loop, raster_io, tone  # noqa: E402
from relief_shading_plugin.core.normalise import normalise_elevation  # noqa: E402

gdal.UseExceptions()


def part_of(name, op, dims, size):
    """The part of the graph (README, Speed) a node of a size x size tile belongs to."""
    if "/Conv_1" in name or "/Conv_2" in name or ("/optimised/" in name and "mix" not in name):
        return "full resolution: the blur (49 taps each way)"
    if "mix" in name:
        return "full resolution: the light mix"
    if op in ("Pow", "Sqrt"):
        return "full resolution: the lights' norm (x ** 0.5)"
    if "/unet/Concat_1" in name or "/unet/Concat_2" in name or "/unet/AveragePool" in name:
        return "full resolution: stacking and averaging the features"
    if len(dims) >= 4 and dims[2] >= size - 110:
        return "full resolution: the rest"
    layout = op in ("Pad", "ReorderInput", "ReorderOutput", "Concat")
    return "U-Net: " + ("convolutions" if op == "Conv" else "padding, layout changes" if layout else "the rest")


def network_profiles(paths, size, threads, dem, runs=7, top=8):
    """The graphs at `paths` on one tile, alternated run by run in one process: medians per part."""
    import onnxruntime
    sessions = []
    for i, path in enumerate(paths):
        options = model.session_options(onnxruntime, threads)
        options.enable_profiling = True
        options.profile_file_prefix = os.path.join(tempfile.gettempdir(), f"profile_speed{i}")
        sessions.append(onnxruntime.InferenceSession(path, options, providers=[model.CPU_PROVIDER]))
    z = gdal.Open(dem).ReadAsArray(1000, 1000, size, size).astype(np.float64)
    tile = normalise_elevation(z, float(z.min()), float(z.max()), 0.1, 0.6)[None, None]
    for _ in range(runs + 1):   # the first run of each warms up
        for session in sessions:
            session.run(None, {session.get_inputs()[0].name: tile})
    print(f"\none {size} x {size} tile on {threads} thread(s), {runs} runs of each graph alternated, medians in ms")
    tables, costliest = [], collections.Counter()
    for path, session in zip(paths, sessions):
        events = json.load(open(profile := session.end_profiling()))
        os.remove(profile)
        timed = [(e["ts"], e["ts"] + e["dur"]) for e in events if e.get("name") == "model_run"][1:]
        per_run = [collections.Counter() for _ in timed]
        for e in events:
            if e.get("cat") != "Node" or not e["name"].endswith("_kernel_time"):
                continue
            run = next((i for i, (a, b) in enumerate(timed) if a <= e["ts"] <= b), None)
            if run is not None:
                dims = next(iter(((e["args"].get("output_type_shape") or [{}])[0]).values()), [])
                per_run[run][part_of(e["name"], e["args"]["op_name"], dims, size)] += e["dur"] / 1000
                costliest[f"{os.path.basename(path)}: {e['name'][:-len('_kernel_time')]} "
                          f"({e['args']['op_name']}, {dims})"] += e["dur"] / 1000 / len(timed)
        parts = {part: np.median([run[part] for run in per_run]) for part in set().union(*per_run)}
        parts["whole tile"] = np.median([(b - a) / 1000 for a, b in timed])
        tables.append(parts)
    names = [os.path.basename(path) for path in paths]
    print(f"{'part':58s}" + "".join(f"{name[:24]:>26s}" for name in names))
    for part in ["whole tile"] + sorted(set().union(*tables) - {"whole tile"}):
        print(f"{part:58s}" + "".join(f"{t.get(part, 0):18.1f} ({100 * t.get(part, 0) / t['whole tile']:3.0f} %)"
                                      for t in tables))
    print("costliest nodes:")
    for name, ms in costliest.most_common(top):
        print(f"  {ms:7.1f} ms  {name}")


STAGES = {"network": (model.ReliefModel, "run"), "reading, normalising": (window_loop.TileShader, "network_input"),
          "blending onto the grid": (window_loop.TileShader, "on_grid"), "tone controls": (tone.Tone, "apply"),
          "writing (GDAL, DEFLATE)": (raster_io.ShadingWriter, "write"),
          "closing the file": (raster_io.ShadingWriter, "commit"), "planning, scan": (public, "plan_shading")}


def stage_profile(dem, path, options, label):
    spent = collections.Counter()

    def timed(stage, function):
        @functools.wraps(function)
        def wrapper(*args, **kwargs):
            started = time.thread_time()
            try:
                return function(*args, **kwargs)
            finally:
                spent[stage] += time.thread_time() - started
        return wrapper

    originals = {stage: getattr(owner, name) for stage, (owner, name) in STAGES.items()}
    for stage, (owner, name) in STAGES.items():
        setattr(owner, name, timed(stage, originals[stage]))
    try:
        output = os.path.join(OUT, "profile.tif")
        for _ in range(2):   # the second run is timed: files and libraries warm
            spent.clear()
            if os.path.exists(output):
                os.remove(output)
            started, cpu = time.perf_counter(), time.process_time()
            shade_dem(dem, output, path, ShadeOptions(**options))
            wall, cpu = time.perf_counter() - started, time.process_time() - cpu
    finally:
        for stage, (owner, name) in STAGES.items():
            setattr(owner, name, originals[stage])
    print(f"\nshade_dem, {label}: {wall:.2f} s wall, {cpu:.2f} CPU s (all threads)")
    for stage, seconds in spent.most_common():
        print(f"  {stage:28s}{seconds:7.2f} CPU s{100 * seconds / cpu:6.0f} %")
    print(f"  {'other (threads of GDAL, Python)':28s}{cpu - sum(spent.values()):7.2f} CPU s")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tiles", type=int, nargs="*", default=[960, 1280])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--size", type=int, default=5000)
    parser.add_argument("--model-file", default=model.shipped_models()[model.DEFAULT_MODEL])
    parser.add_argument("--against", help="another graph (e.g. the network as exported) alternated with it")
    parser.add_argument("--no-run", action="store_true", help="the network only")
    args = parser.parse_args()
    os.makedirs(OUT, exist_ok=True)
    dem = bench_dem(args.size)
    print(f"load average {os.getloadavg()[0]:.2f}")
    for size in args.tiles:
        network_profiles([args.model_file] + ([args.against] if args.against else []), size, args.threads, dem)
    if not args.no_run:
        stage_profile(dem, args.model_file, {"precision": "float"}, "defaults")
        stage_profile(dem, args.model_file, {"precision": "float", **TONES}, "the four tone controls")
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
