"""Validation figures on the validation region, computed exactly as the project's yardstick
(../shared/eval/interlaken_metrics.py): same 10 m cells, slope thresholds, band-pass, SSIM."""
import textwrap

import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
from scipy.ndimage import gaussian_filter
from skimage.metrics import structural_similarity

from relief_shading_plugin.core.normalise import normalise_elevation
from relief_shading_plugin.core.sampling import sample_axes
from relief_shading_plugin.core.tiling import SIZE_MULTIPLE
from training.pairs import slope_degrees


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


def strip_window(pair):
    """Rows, columns and geotransform of a pair's validation strip."""
    rows, cols = pair.window("validation")
    gt = pair.geotransform
    return rows, cols, (gt[0] + cols.start * gt[1], gt[1], 0.0, gt[3] + rows.start * gt[5], 0.0, gt[5])


def padded_input(dem, z_range, border):
    """Network input for a whole grid: normalised, mirrored out by `border` and up to a multiple
    of 32 (the core's point reflection at the edges), plus the offset of the grid in it."""
    h, w = dem.shape
    H, W = (-(-(n + 2 * border) // SIZE_MULTIPLE) * SIZE_MULTIPLE for n in (h, w))
    read = lambda row, col, height, width: dem[row:row + height, col:col + width]
    padded = sample_axes(read, np.arange(H) - border, np.arange(W) - border, h, w, limits=(dem.min(), dem.max()))
    return normalise_elevation(padded, *z_range), (h, w)


class Validator:
    """Shades the whole prepared grid in one window and scores the validation strip beside gdaldem's
    `hillshades` of it (8-bit, by name: training/prepare.py's gdaldem_hillshades)."""

    def __init__(self, pair, border, hillshades):
        self.rows, self.cols, self.geotransform = strip_window(pair)
        self.manual = np.nan_to_num(pair.relief[self.rows, self.cols], nan=0.0)
        self.slope = slope_degrees(pair.dem[self.rows, self.cols], pair.cell_size)
        self.srs_wkt = pair.srs_wkt
        self.network_input, self.grid_shape = padded_input(pair.filled_dem(), pair.z_range, border)
        self.border = border
        self.hillshades = {name: shading.astype(np.float64) / 255.0 for name, shading in hillshades.items()}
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
