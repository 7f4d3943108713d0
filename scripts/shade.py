"""`make shade`: shade a DEM through qgis_process and draw it beside a standard hillshade.

    python scripts/shade.py [DEM] -- [NAME=VALUE ...]

Without DEM it shades the Cumberland Mountains DEM that Debian's matplotlib carries. Writes
out/<name>_neural.tif and out/<name>_neural.png (neural shading | gdaldem hillshade).
"""
import math
import os
import subprocess
import sys

import matplotlib
import numpy as np
from osgeo import gdal, osr

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402 (after choosing the backend)

from qgis_run import ROOT, shade  # noqa: E402

gdal.UseExceptions()
osr.UseExceptions()

OUT = os.path.join(ROOT, "out")
SAMPLE = "/usr/share/matplotlib/mpl-data/sample_data/jacksboro_fault_dem.npz"


def sample_dem():
    """The matplotlib sample as a GeoTIFF in EPSG:4326 (its ymin and ymax fields are swapped)."""
    data = np.load(SAMPLE)
    z = data["elevation"].astype(np.float32)
    north = max(float(data["ymin"]), float(data["ymax"]))
    path = os.path.join(OUT, "jacksboro_fault_dem.tif")
    dataset = gdal.GetDriverByName("GTiff").Create(path, z.shape[1], z.shape[0], 1, gdal.GDT_Float32)
    dataset.SetGeoTransform((float(data["xmin"]), float(data["dx"]), 0, north, 0, -float(data["dy"])))
    dataset.SetProjection(osr.SRS_WKT_WGS84_LAT_LONG)
    dataset.GetRasterBand(1).WriteArray(z)
    dataset = None
    return path


def standard_hillshade(dem, path):
    srs = gdal.Open(dem).GetSpatialRef()
    scale = ["-s", "111120"] if srs is not None and srs.IsGeographic() else []
    subprocess.run(["gdaldem", "hillshade", "-q", "-compute_edges", *scale, dem, path], check=True)
    return path


def show(ax, path, title):
    dataset = gdal.Open(path)
    x0, dx, _, y0, _, dy = dataset.GetGeoTransform()
    x1, y1 = x0 + dx * dataset.RasterXSize, y0 + dy * dataset.RasterYSize
    srs = dataset.GetSpatialRef()
    aspect = 1 / math.cos(math.radians((y0 + y1) / 2)) if srs is not None and srs.IsGeographic() else 1
    image = np.ma.masked_equal(dataset.ReadAsArray(), 0)
    ax.imshow(image, cmap="gray", vmin=0, vmax=255, extent=(x0, x1, y1, y0) if dy > 0 else (x0, x1, y1, y0),
              aspect=aspect, interpolation="lanczos")
    ax.set_title(title, fontsize=10)
    ax.set_xticks([])
    ax.set_yticks([])


def main(argv):
    split = argv.index("--") if "--" in argv else len(argv)
    dem = argv[0] if split > 0 else None
    parameters = dict(arg.split("=", 1) for arg in argv[split + 1:])
    os.makedirs(OUT, exist_ok=True)
    dem = os.path.abspath(dem) if dem else sample_dem()
    name = os.path.splitext(os.path.basename(dem))[0]
    output = os.path.join(OUT, f"{name}_neural.tif")
    _, results = shade({"INPUT": dem, **parameters, "OUTPUT": output},
                       os.path.join(ROOT, "build"), os.path.join(OUT, ".qgis-profile"))
    for line in results["log"]["info"]:
        print(line)
    hillshade = standard_hillshade(dem, os.path.join(OUT, f"{name}_gdaldem.tif"))
    metadata = gdal.Open(output).GetMetadata()
    figure, axes = plt.subplots(1, 2, figsize=(12, 6.5))
    show(axes[0], output, f"Neural hillshade: {metadata.get('NEURAL_HILLSHADE_MODEL')}, "
                          f"light {metadata.get('NEURAL_HILLSHADE_AZIMUTH')} deg, "
                          "K " + " - ".join(f"{float(k):.2g}" for k in metadata["NEURAL_HILLSHADE_K_RANGE"].split()))
    show(axes[1], hillshade, "gdaldem hillshade (315 deg, 45 deg)")
    figure.suptitle(name, fontsize=12)
    figure.text(0.5, 0.01, f"Model: {metadata.get('TIFFTAG_COPYRIGHT')}", ha="center", fontsize=8)
    figure.tight_layout(rect=(0, 0.03, 1, 0.97))
    png = os.path.join(OUT, f"{name}_neural.png")
    figure.savefig(png, dpi=100)
    print(f"wrote {output}\nwrote {png}")


if __name__ == "__main__":
    main(sys.argv[1:])
