"""Validation figures on the validation region, computed exactly as the project's yardstick
(../shared/eval/interlaken_metrics.py): same 10 m cells, slope thresholds, band-pass, SSIM."""
import textwrap

import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
from osgeo import gdal
from scipy.ndimage import gaussian_filter
from skimage.metrics import structural_similarity

from relief_shading_plugin.core.normalise import normalise_elevation
from relief_shading_plugin.core.sampling import sample_axes
from relief_shading_plugin.core.tiling import SIZE_MULTIPLE
from training.prepare import NODATA, slope_degrees

BASELINES = {"gdaldem": {}, "gdaldem-multidir": {"multiDirectional": True}, "gdaldem-igor": {"igor": True}}


def figures(shading, manual, slope):
    relief, flat = slope > 5, slope < 2
    band = lambda a: gaussian_filter(a, 1) - gaussian_filter(a, 8)
    fine = lambda a: gaussian_filter(a, 0.5) - gaussian_filter(a, 2)
    return {
        "detail_energy": float(band(shading)[relief].std() / band(manual)[relief].std()),
        "edge_energy": float(fine(shading)[relief].std() / fine(manual)[relief].std()),
        "mse": float(np.mean((shading - manual) ** 2)),
        "r_relief": float(np.corrcoef(shading[relief], manual[relief])[0, 1]),
        "r_detail": float(np.corrcoef(band(shading)[relief], band(manual)[relief])[0, 1]),
        "flat_std": float(shading[flat].std()),
        "ssim": float(structural_similarity(shading, manual, data_range=1.0, gaussian_weights=True,
                                            sigma=1.5, use_sample_covariance=False)),
    }


def mem_raster(array, geotransform, srs_wkt, nodata=None):
    ds = gdal.GetDriverByName("MEM").Create("", array.shape[1], array.shape[0], 1, gdal.GDT_Float32)
    ds.SetGeoTransform(geotransform)
    ds.SetProjection(srs_wkt)
    if nodata is not None:
        ds.GetRasterBand(1).SetNoDataValue(nodata)
    ds.GetRasterBand(1).WriteArray(array)
    return ds


def write_geotiff(path, array, geotransform, srs_wkt):
    gdal.GetDriverByName("GTiff").CreateCopy(path, mem_raster(array, geotransform, srs_wkt), options=["COMPRESS=DEFLATE"])


def padded_input(dem, z_range, border):
    """Network input for a whole grid: normalised, mirrored out by `border` and up to a multiple
    of 32 (the core's point reflection at the edges), plus the offset of the grid in it."""
    h, w = dem.shape
    H, W = (-(-(n + 2 * border) // SIZE_MULTIPLE) * SIZE_MULTIPLE for n in (h, w))
    read = lambda row, col, height, width: dem[row:row + height, col:col + width]
    padded = sample_axes(read, np.arange(H) - border, np.arange(W) - border, h, w, limits=(dem.min(), dem.max()))
    return normalise_elevation(padded, *z_range), (h, w)


class Validator:
    """Shades the whole prepared grid in one window and scores the validation strip."""

    def __init__(self, pair, border):
        self.rows, self.cols = pair.window("validation")
        dem = pair.dem[self.rows, self.cols]
        self.manual = np.nan_to_num(pair.relief[self.rows, self.cols], nan=0.0)
        self.slope = slope_degrees(dem, pair.cell_size)
        gt = pair.geotransform
        self.geotransform = (gt[0] + self.cols.start * gt[1], gt[1], 0.0, gt[3] + self.rows.start * gt[5], 0.0, gt[5])
        self.srs_wkt = pair.srs_wkt
        self.network_input, self.grid_shape = padded_input(pair.filled_dem(), pair.z_range, border)
        self.border = border
        source = mem_raster(np.nan_to_num(dem, nan=NODATA), self.geotransform, self.srs_wkt, NODATA)
        self.hillshades = {name: gdal.DEMProcessing("", source, "hillshade", format="MEM", computeEdges=True,
                                                    **options).ReadAsArray().astype(np.float64) / 255.0
                           for name, options in BASELINES.items()}
        self.baselines = {name: figures(hs, self.manual, self.slope) for name, hs in self.hillshades.items()}

    def strip(self, run_network):
        """The validation strip shaded by `run_network` (N x 1 x H x W float32 -> central crop)."""
        out = run_network(self.network_input[None, None])[0, 0]
        h, w = self.grid_shape
        return out[:h, :w][self.rows, self.cols].astype(np.float64)

    def evaluate(self, shading):
        return figures(shading, self.manual, self.slope)

    def table(self, rows):
        lines = [f"{'':18s}{'mse':>8s}{'r_relief':>9s}{'r_detail':>9s}{'flat_std':>9s}{'ssim':>7s}"
                 f"{'detail_e':>9s}{'edge_e':>7s}"]
        for name, f in {**rows, **self.baselines}.items():
            lines.append(f"{name:18s}{f['mse']:8.4f}{f['r_relief']:9.3f}{f['r_detail']:9.3f}"
                         f"{f['flat_std']:9.3f}{f['ssim']:7.3f}{f['detail_energy']:9.2f}{f['edge_energy']:7.2f}")
        return "\n".join(lines)

    def picture(self, shading, path, title, attribution):
        panels = {"manual (swisstopo SMR100)": self.manual, "neural": shading, "gdaldem hillshade": self.hillshades["gdaldem"]}
        fig, axes = plt.subplots(1, 3, figsize=(7.5, 6.6))
        for ax, (name, image) in zip(axes, panels.items()):
            ax.imshow(image, cmap="gray", vmin=0, vmax=1, interpolation="nearest")
            ax.set_title(name, fontsize=9)
            ax.axis("off")
        fig.suptitle(title, fontsize=9)
        fig.text(0.5, 0.01, "\n".join(textwrap.wrap(attribution, 100)), ha="center", fontsize=7)
        fig.tight_layout(rect=(0, 0.05, 1, 0.97))
        fig.savefig(path, dpi=90)
        plt.close(fig)
