"""`make bench`: how fast Neural Hillshade shades, beside gdaldem hillshade on the same DEM.

    python scripts/bench.py [--repeat 3] [--size 5000] [--large 20000] [--model NAME | --model-file PATH]
                            [--baseline COMMIT] [--no-cluster]

Builds a SIZE x SIZE DEM from real terrain (../shared/data/dems, resampled), shades it from
qgis_process (start-up included) and from the core in each mode, runs gdaldem hillshade on it,
and shades a LARGE x LARGE DEM (a VRT, read window by window) for memory. Then the command line
on local Dask workers (one core each): SIZE x SIZE on 1 worker in one block (the throughput of a
core), and LARGE x LARGE in one process (no Dask, all cores) and on 1 and 2 workers in the default
blocks (along the tile lattice); their stages (scan, shading, COG), tiles and the peak RSS of a
worker come from the command's own lines. Each case runs in its
own process; its peak RSS comes from the kernel; the SIZE x SIZE cases run in rounds (each case once
per round), so that a busy minute of this shared machine slows them alike. With --baseline, the core
and the models of that commit shade too, in the same rounds (before and after a change). Prints a
table, what the tone controls and the colour relief add, and writes out/bench.json with the load average.
"""
import argparse
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import time

from osgeo import gdal, osr

from qgis_run import PLUGIN, ROOT, qgis_environment

sys.path.insert(0, ROOT)
from relief_shading_plugin.core import group  # noqa: E402
from relief_shading_plugin.core.model import INT8_SUFFIX, shipped_models  # noqa: E402

gdal.UseExceptions()
osr.UseExceptions()

OUT = os.path.join(ROOT, "out", "bench")
SOURCE = os.path.join(ROOT, "..", "shared", "data", "dems", "gabon_tropical_hills_3arcsec.tif")
CELL = 20.0   # metres: the terrain of 1201 x 1201 3" cells stretched to the bench size
CORE = ("import sys, time; sys.path.insert(0, {root!r});"
        "from relief_shading_plugin.core import shade_dem, ShadeOptions;"
        "shade_dem({dem!r}, {out!r}, {model!r}, ShadeOptions(**{options!r}){colours})")


PREVIEW = 1000   # cells a side of the preview extent, in the middle of the bench DEM
# every tone control of the parameter table, each at a setting that changes the shading (a new control
# without one here stops the bench: its cost would go unmeasured)
TONE_SETTINGS = {"aerial_perspective": 0.5, "contrast": 1.3, "brightness": 0.2, "flat_detail": 0.5}
TONES = {control.name: TONE_SETTINGS[control.name] for control in group("tone")}
PLAIN, TONED = ", large tiles chosen per raster, float", ", all four tone controls, float"   # row names' ends
COLOURED = ", colour relief in swiss, float"
# what a row of each ending adds to the plain row, and the most it may add (per cent)
ADDED = {TONED: ("the four tone controls add", 10), COLOURED: ("the colour relief adds", 15)}


def preview_extent(size):
    """The extent (in the bench DEM's CRS) of its central PREVIEW x PREVIEW cells."""
    x0, y0 = 500000 + (size - PREVIEW) / 2 * CELL, 9950000 - (size - PREVIEW) / 2 * CELL
    return (x0, y0 - PREVIEW * CELL, x0 + PREVIEW * CELL, y0)


def view_bench_options(description):
    """The options of the benches of views (bench_views.py, bench_live_view.py); the output folder made."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--views", type=int, default=10)
    parser.add_argument("--size", type=int, default=5000)
    os.makedirs(OUT, exist_ok=True)
    return parser.parse_args()


def bench_dem(size, vrt=False):
    """Real hills and coast of Gabon resampled to size x size cells of 20 m, in UTM 32S."""
    path = os.path.join(OUT, f"dem{size}." + ("vrt" if vrt else "tif"))
    if not os.path.exists(path):
        srs = osr.SpatialReference()
        srs.ImportFromEPSG(32732)
        extent = size * CELL
        gdal.Translate(path, SOURCE, format="VRT" if vrt else "GTiff", width=size, height=size,
                       resampleAlg="cubic", outputSRS=srs.ExportToWkt(), outputType=gdal.GDT_Float32,
                       outputBounds=[500000, 9950000, 500000 + extent, 9950000 - extent],
                       creationOptions=[] if vrt else ["TILED=YES"])
    return path


def measure(command, env=None):
    """(wall seconds, peak RSS in MB, stdout) of a command in its own process (its largest process,
    where it starts others)."""
    started = time.perf_counter()
    with open(os.path.join(OUT, "stdout.txt"), "w+") as stdout:
        process = subprocess.Popen(command, env=env, stdout=stdout, stderr=subprocess.PIPE)
        _, status, usage = os.wait4(process.pid, 0)
        seconds = time.perf_counter() - started
        if os.waitstatus_to_exitcode(status):
            raise RuntimeError(f"{command[:3]} failed: {process.stderr.read().decode()[-2000:]}")
        stdout.seek(0)
        return seconds, usage.ru_maxrss / 1024, stdout.read()


def core_case(dem, model, options, root=ROOT, colours=None):
    """shade_dem in its own process, with the core of the tree at `root` (this one, or a baseline's); with
    `colours`, the colour relief in that table."""
    out = os.path.join(OUT, "core.tif")
    colours = f", colours={colours!r}" if colours else ""
    return [sys.executable, "-c", CORE.format(root=root, dem=dem, out=out, model=model, options=options,
                                              colours=colours)]


def baseline_tree(commit):
    """The core and the models of `commit`, unpacked from git once into out/bench/baseline-COMMIT."""
    folder = os.path.join(OUT, f"baseline-{commit}")
    if not os.path.isdir(folder):
        os.makedirs(folder)
        archive = subprocess.run(["git", "archive", commit, "relief_shading_plugin", "models", "metadata.txt"],
                                 cwd=ROOT, check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", folder], input=archive, check=True)
    return folder


def qgis_case(dem, model):
    return ["qgis_process.bin", "run", "neuralhillshade:shade", "--", f"INPUT={dem}", f"MODEL_FILE={model}",
            f"OUTPUT={os.path.join(OUT, 'qgis.tif')}"]


# what the command line says of its stages, on local workers
CLI_LINES = {"scan_s": r"Scanned [\d,]+ cells in ([\d.]+) s", "tiles": r"Shaded (\d+) tiles",
             "computed_cells": r"\(([\d,]+) cells computed\)", "blocks": r"in (\d+) blocks? in",
             "shade_s": r"blocks? in ([\d.]+) s", "worker_peak_rss_mb": r"peak memory of a worker (\d+) MB",
             "cog_s": r"the Cloud-Optimized GeoTIFF in ([\d.]+) s"}


def cli_case(dem, model, workers, block=None):
    command = os.path.join(os.path.dirname(sys.executable), "neural-hillshade")
    return [command, "--model-file", model, *(["--workers", str(workers)] if workers else []),
            *(["--block-size", str(block)] if block else []), dem, os.path.join(OUT, "cli.tif")]


def cli_stages(stdout):
    found = {name: re.search(pattern, stdout) for name, pattern in CLI_LINES.items()}
    return {name: float(match.group(1).replace(",", "")) for name, match in found.items() if match}


def gdaldem_case(dem):
    return ["gdaldem", "hillshade", "-q", "-compute_edges", dem, os.path.join(OUT, "gdaldem.tif")]


def speed_cases(dem, model, env, size, baseline=None):
    """The 5000 x 5000 rows: gdaldem, qgis_process and the core in each mode; with `baseline` (a commit),
    that tree's core and models beside this one's, in the same rounds."""
    cases = [
        ("gdaldem hillshade", gdaldem_case(dem), None),
        ("qgis_process, default (auto precision, large tiles)", qgis_case(dem, model), env),
        ("core" + PLAIN, core_case(dem, model, {"precision": "float"}), None),
        ("core, large tiles fixed at 1024, float", core_case(dem, model, {"precision": "float", "tile_size": 1024}),
         None),
        ("core, paper tiles 256/156, float", core_case(dem, model, {"precision": "float", "tile_size": 256}), None),
        ("core" + TONED, core_case(dem, model, {"precision": "float", **TONES}), None),
        ("core" + COLOURED, core_case(dem, model, {"precision": "float"}, colours="swiss"), None),
        (f"core, preview EXTENT of {PREVIEW} x {PREVIEW} cells, float",
         core_case(dem, model, {"precision": "float", "extent": preview_extent(size)}), None, PREVIEW ** 2),
    ]
    if os.path.exists(model[:-len(".onnx")] + INT8_SUFFIX):
        cases.insert(2, ("core, large tiles, int8", core_case(dem, model, {"precision": "int8"}), None))
    if baseline:
        tree = baseline_tree(baseline)
        old_model = os.path.join(tree, "models", os.path.basename(model))
        cases += [(f"core at {baseline}" + PLAIN,
                   core_case(dem, old_model, {"precision": "float"}, tree), None),
                  (f"core at {baseline}" + TONED,
                   core_case(dem, old_model, {"precision": "float", **TONES}, tree), None)]
    return cases


def measured_rows(cases, repeat, cells):
    """Each case `repeat` times, in rounds (every case once per round, so that a busier minute of the
    machine slows them all alike); the median of each."""
    runs = {name: [] for name, *_ in cases}
    for _ in range(repeat):
        for name, command, case_env, *_ in cases:
            runs[name].append(measure(command, case_env))
    rows = []
    for name, _, _, *case_cells in cases:
        rows.append({"mode": name, "cells": case_cells[0] if case_cells else cells,
                     "seconds": statistics.median(r[0] for r in runs[name]),
                     "peak_rss_mb": max(r[1] for r in runs[name]), "runs": [r[0] for r in runs[name]]})
        print(f"  {name}: {rows[-1]['seconds']:.2f} s", file=sys.stderr)
    return rows


def large_rows(model, large):
    """Memory: LARGE x LARGE (a VRT, read window by window) with the defaults, once."""
    seconds, rss, _ = measure(core_case(bench_dem(large, vrt=True), model, {}))
    return [{"mode": f"core, {large} x {large} VRT, default", "cells": large ** 2, "seconds": seconds,
             "peak_rss_mb": rss, "runs": [seconds]}]


def cluster_rows(dem, model, size, large):
    """The command line on local workers, with its stages from its own lines."""
    cluster = [(f"cli, {size} x {size}, 1 local worker, one block", dem, size, 1, size)]
    if large:
        cluster += [(f"cli, {large} x {large} VRT, " + (f"{workers} local worker{'s' * (workers > 1)}"
                                                         if workers else "one process (no Dask)"),
                     bench_dem(large, vrt=True), large, workers, None) for workers in (None, 1, 2)]
    rows = []
    for name, source, cells, workers, block in cluster:
        seconds, rss, stdout = measure(cli_case(source, model, workers, block))
        rows.append({"mode": name, "cells": cells ** 2, "seconds": seconds, "peak_rss_mb": rss, "runs": [seconds],
                     "workers": workers, **cli_stages(stdout)})
        print(f"  {name}: {seconds:.2f} s", file=sys.stderr)
    return rows


def print_rows(rows):
    gdaldem = rows[0]["seconds"] / rows[0]["cells"]
    print(f"\n{'mode':56s}{'cells':>12s}{'seconds':>9s}{'Mcells/s':>10s}{'peak RSS MB':>13s}{'x gdaldem':>11s}")
    for row in rows:
        row["mcells_per_s"] = row["cells"] / row["seconds"] / 1e6
        row["ratio_to_gdaldem"] = row["seconds"] / row["cells"] / gdaldem
        print(f"{row['mode']:56s}{row['cells']:12,d}{row['seconds']:9.2f}{row['mcells_per_s']:10.2f}"
              f"{row['peak_rss_mb']:13.0f}{row['ratio_to_gdaldem']:11.1f}")
    seconds = {row["mode"]: row["seconds"] for row in rows}
    for ending, (what, target) in ADDED.items():
        for mode in (mode for mode in seconds if mode.endswith(ending)):
            plain = seconds[mode[:-len(ending)] + PLAIN]
            print(f"{mode[:-len(ending)]}: {what} {100 * (seconds[mode] / plain - 1):.0f} % (target: {target} % at "
                  "most)")
    workers = [row for row in rows if row.get("workers")]
    if workers:
        print(f"\n{'on local workers':56s}{'scan s':>8s}{'shade s':>9s}{'COG s':>7s}{'blocks':>7s}{'tiles':>7s}"
              f"{'Mcomputed/s/core':>18s}{'worker RSS MB':>15s}")
    for row in workers:
        rate = row["computed_cells"] / row["shade_s"] / row["workers"] / 1e6
        print(f"{row['mode']:56s}{row['scan_s']:8.1f}{row['shade_s']:9.1f}{row['cog_s']:7.1f}{row['blocks']:7.0f}"
              f"{row['tiles']:7.0f}{rate:18.2f}{row['worker_peak_rss_mb']:15.0f}")
    large = [row for row in rows if row["mode"].startswith("cli, ") and "VRT" in row["mode"]]
    one, two = (next((r for r in large if r.get("workers") == w), None) for w in (None, 2))
    if one and two:   # the cluster's target: two one-core workers at least 0.95 x one process on both cores
        print(f"\n{two['mode']}: {one['seconds'] / two['seconds']:.2f} x the throughput of one process (the "
              "command, COG included)")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--size", type=int, default=5000)
    parser.add_argument("--large", type=int, default=20000, help="0 skips the memory case")
    parser.add_argument("--model", default="neural_swisstopo_smr100", help="a shipped model")
    parser.add_argument("--model-file", help="any model file, instead of a shipped one")
    parser.add_argument("--baseline", help="a commit whose core and models also shade, in the same rounds")
    parser.add_argument("--no-cluster", action="store_true", help="skip the command line's rows")
    args = parser.parse_args()
    model = args.model_file or shipped_models()[args.model]
    os.makedirs(OUT, exist_ok=True)
    dem = bench_dem(args.size)
    profile = os.path.join(OUT, "qgis-profile")
    env = qgis_environment(os.path.join(ROOT, "build"), profile)
    if not os.path.isdir(profile):
        os.makedirs(profile)
        subprocess.run(["qgis_process.bin", "plugins", "enable", PLUGIN], env=env, check=True, capture_output=True)
    load = os.getloadavg()
    rows = measured_rows(speed_cases(dem, model, env, args.size, args.baseline), args.repeat, args.size ** 2)
    if args.large:
        rows += large_rows(model, args.large)
    if not args.no_cluster:
        rows += cluster_rows(dem, model, args.size, args.large)
    print_rows(rows)
    machine = {"date": time.strftime("%Y-%m-%d %H:%M"), "cpu": platform.processor() or platform.machine(),
               "cores": os.cpu_count(), "python": platform.python_version(), "model": os.path.basename(model),
               "repeat": args.repeat, "load_average_before": load[0], "load_average_after": os.getloadavg()[0]}
    with open(os.path.join(ROOT, "out", "bench.json"), "w") as f:
        json.dump({"machine": machine, "rows": rows}, f, indent=2)
    print(f"\n{machine}\nwrote out/bench.json")


if __name__ == "__main__":
    main()
