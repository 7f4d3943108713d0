"""Random training tiles from DEM + relief pairs, with the paper's augmentations and softened DEMs."""
import numpy as np
import torch

from relief_shading_plugin.core.errors import ShadingError
from relief_shading_plugin.core.normalise import normalise_elevation
from training.degrade import soften
from training.pairs import slope_degrees


def window_sums(mask, size):
    """sums[r, c] = mask[r:r + size, c:c + size].sum(), by an integral image."""
    s = np.pad(mask.astype(np.int64).cumsum(0).cumsum(1), ((1, 0), (1, 0)))
    return s[size:, size:] - s[:-size, size:] - s[size:, :-size] + s[:-size, :-size]


class Sampler:
    """Random training tiles from one or more pairs, with the paper's augmentations plus transposition.

    `sources` holds a TrainingSource (training/pairs.py) per DEM source. A pair is drawn in
    proportion to its tile positions, so every trained cell counts alike. Batches come on `device`.
    """

    def __init__(self, sources, geometry, cfg, z_range, device="cpu"):
        self.geometry, self.cfg, self.z_range, self.device = geometry, cfg, z_range, device
        self.sources = [self._source(*source) for source in sources]
        counts = np.array([len(source["positions"]) for source in self.sources], float)
        self.share = counts / counts.sum()
        # the cartographer's grey for flat land, the target of artificial flat tiles (the relief's own
        # tone, whichever DEM finds the flats)
        tones = np.concatenate([source["flat_tones"] for source in self.sources])
        self.flat_tone = float(np.median(tones)) if len(tones) else None
        self.near_flat = [(i, p) for i, source in enumerate(self.sources) for p in source["near_flat"]]

    def _source(self, pair, flat_weight, softening):
        n, o, b = self.geometry.input_size, self.geometry.output_size, self.geometry.border
        valid = pair.masks["train"] & ~np.isnan(pair.dem) & ~np.isnan(pair.relief)
        positions = np.argwhere(window_sums(valid, n) == n * n)
        if not len(positions):
            raise ShadingError(f"The train region holds no complete {n} x {n} tile of valid DEM and relief.")
        flat = valid & (slope_degrees(pair.dem, pair.cell_size) < 2)
        learnt_flats = flat_weight > 0
        # near-flat tiles: at least half of the output crop is flat (lakes, plains)
        flat_share = window_sums(flat, o)[positions[:, 0] + b, positions[:, 1] + b] / o ** 2
        return {"elevation": pair.filled_dem().astype(np.float32),
                "cell_size": pair.cell_size, "softening": softening,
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
            if source["softening"] is not None:   # in metres: rounded to whole metres as SRTM is
                x = soften(x, rng, source["cell_size"], source["softening"])
            x = normalise_elevation(x, *self.z_range)
            if shifted:   # the same lake or plain at another elevation
                x = x + np.float32(rng.uniform(-x.min(), 1.0 - x.max()))
        if rng.random() < self.cfg.transpose_rate:   # keeps the light in the upper left
            x, y, w = x.T, y.T, w.T
        return x, y, w

    def batch(self, rng):
        tiles = zip(*(self.tile(rng) for _ in range(self.cfg.batch_size)))
        # non-blocking: the GPU goes on with the last step while this batch is copied
        return tuple(torch.from_numpy(np.stack(t)[:, None].copy()).to(self.device, non_blocking=True) for t in tiles)
