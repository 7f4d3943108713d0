"""The live view's bench rows: in a real desktop QGIS under Xvfb, a 1000 x 700-pixel canvas panned N times
at each zoom (the DEM's cells, 2.5x and 5x) for the grey view and N for the colour relief in swiss,
alternated: the seconds from setting the canvas's extent to the end of the canvas's render after the
view was drawn (median of N; the first view of each zoom apart), and of that, until the view was drawn.
On the DEMs of bench_views.py: the 5000 x 5000 bench DEM (bench.py's, 20 m cells, no nodata), its
terrain warped to UTM 32N (nodata in its margin) and the Kattegat coast with its sea as nodata.

    python scripts/bench_live_view.py [--views 10] [--size 5000]

Needs dist/neural_hillshade.zip (make package); writes out/bench/live_view/NAME/report.json.
"""
import os
import sys

from bench import OUT, bench_dem, view_bench_options
from bench_views import margin_dem, sea_dem

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tests", "gui"))
from run_live_view import run_live_view  # noqa: E402


def rows(report, name):
    canvas = "x".join(str(side) for side in report["canvas"])
    for zoom in report["zooms"]:
        cells = " x ".join(str(side) for side in zoom["cells"])
        colours = "grey" if zoom["colours"] == "grey" else f"colour relief in {zoom['colours']}"
        yield (f"{name}: live view {canvas} px, zoom {zoom['zoom']:g}x, {colours} ({cells} cells of "
               f"{zoom['cell_size']:.4g} m): "
               f"{zoom['median']:.2f} s to the drawn map, {zoom['median_shaded']:.2f} s to the view's layer, "
               f"{zoom['median_core']:.2f} s of shade_dem "
               f"(median of {len(zoom['total'])}; first view {zoom['first'][0]:.2f} s)")


def main():
    options = view_bench_options(__doc__.split("\n\n")[0])
    for dem in (bench_dem(options.size), margin_dem(options.size), sea_dem()):
        name = os.path.basename(dem)
        done, report = run_live_view(os.path.join(OUT, "live_view", os.path.splitext(name)[0]), dem, bench=True,
                                     views=options.views, timeout=1200)
        if report is None or "error" in report:
            raise SystemExit(report["error"] if report else done.stdout + done.stderr)
        for row in rows(report, name):
            print(row, flush=True)
        print(f"load average at the end: {' '.join(f'{load:.2f}' for load in report['load'])}", flush=True)


if __name__ == "__main__":
    main()
