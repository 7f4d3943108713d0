"""Where a run's time goes: the network per operator (onnxruntime's profiler) and a run per stage.

    python scripts/profile_speed.py [--tiles 960 1280] [--model-file PATH] [--size 5000] [--threads 1]

1. The network on one tile of each size (real terrain from the bench DEM), on `threads`: per
   operator type, split into the full-resolution part (slope features, lights, the light mix and
   its blur: every tensor as large as the tile) and the U-Net (on 2 x 2 cells and coarser), and the
   costliest nodes.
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
import relief_shading_plugin.core.shade as public  # noqa: E402
from relief_shading_plugin.core import blocks, model, raster_io, tone  # noqa: E402
from relief_shading_plugin.core.normalise import normalise_elevation  # noqa: E402


def network_profile(path, size, threads, dem, runs=4, top=12):
    import onnxruntime
    options = model.session_options(onnxruntime, threads)
    options.enable_profiling, options.profile_file_prefix = True, os.path.join(tempfile.gettempdir(), "profile_speed")
    session = onnxruntime.InferenceSession(path, options, providers=[model.CPU_PROVIDER])
    z = gdal.Open(dem).ReadAsArray(0, 0, size, size).astype(np.float64)
    tile = normalise_elevation(z, float(z.min()), float(z.max()), 0.1, 0.6)[None, None]
    for _ in range(runs + 1):
        session.run(None, {session.get_inputs()[0].name: tile})
    events = json.load(open(profile := session.end_profiling()))
    os.remove(profile)
    timed = [e for e in events if e.get("name") == "model_run"][1:]   # the first run warms up
    nodes = [e for e in events if e.get("cat") == "Node" and e["name"].endswith("_kernel_time")
             and e["ts"] >= timed[0]["ts"]]
    parts, kinds, costliest = collections.Counter(), collections.Counter(), collections.Counter()
    for event in nodes:
        shape = (event["args"].get("output_type_shape") or [{}])[0]
        dims = next(iter(shape.values()), [])
        part = "full resolution" if len(dims) >= 4 and dims[2] >= size - 110 else "U-Net"
        ms = event["dur"] / 1000 / len(timed)
        parts[part] += ms
        kinds[part, event["args"]["op_name"]] += ms
        costliest[f"{event['name'][:-len('_kernel_time')]} ({event['args']['op_name']}, {dims})"] += ms
    total = sum(r["dur"] for r in timed) / len(timed) / 1000
    print(f"\n{os.path.basename(path)}, one {size} x {size} tile on {threads} thread(s): {total:.0f} ms")
    print(f"{'part':18s}{'operator':16s}{'ms':>8s}{'share':>8s}")
    for part, ms in parts.most_common():
        print(f"{part:18s}{'(all)':16s}{ms:8.1f}{100 * ms / total:7.0f} %")
        for (p, op), op_ms in kinds.most_common():
            if p == part and op_ms >= 0.005 * total:
                print(f"{'':18s}{op:16s}{op_ms:8.1f}{100 * op_ms / total:7.0f} %")
    print("costliest nodes:")
    for name, ms in costliest.most_common(top):
        print(f"  {ms:7.1f} ms  {name}")


STAGES = {"network": (model.ReliefModel, "run"), "reading, normalising": (blocks.TileShader, "network_input"),
          "blending onto the grid": (blocks.TileShader, "on_grid"), "tone controls": (tone.Tone, "apply"),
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
    parser.add_argument("--no-run", action="store_true", help="the network only")
    args = parser.parse_args()
    os.makedirs(OUT, exist_ok=True)
    dem = bench_dem(args.size)
    print(f"load average {os.getloadavg()[0]:.2f}")
    for size in args.tiles:
        network_profile(args.model_file, size, args.threads, dem)
    if not args.no_run:
        stage_profile(dem, args.model_file, {"precision": "float"}, "defaults")
        stage_profile(dem, args.model_file, {"precision": "float", **TONES}, "the four tone controls")
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
