"""Training settings: the defaults train the shipped model; a JSON file overrides any of them."""
import dataclasses
import json
import os
from dataclasses import dataclass
from typing import Optional

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
INTERLAKEN = os.path.join(ROOT, "training", "data")   # swisstopo's pair, committed (see its README)
DHM25 = os.path.join(INTERLAKEN, "dem_dhm25_25m.tif")
TERRAIN_TILES = os.path.join(INTERLAKEN, "dem_terraintiles_25m.tif")
WEST = (2627000, 1165000, 2635000, 1175000)   # all relief west of the validation line E 2 635 000


@dataclass
class Config:
    relief: str = os.path.join(INTERLAKEN, "relief_smr100_5m.tif")
    # DEMs the relief is learnt from, each over its train region (bbox or WKT in the DEM's CRS). The north
    # is read from both DEMs: the same relief from a crisp and a soft DEM source. flat_weight: weight in
    # the loss of cells flatter than 2 degrees (Terrain Tiles' lakes lie 1.5 m below their level, and
    # the relief draws them in other tones in the south: the lakes are learnt from DHM25 alone)
    sources: tuple = ({"dem": DHM25, "train_region": (2628750, 1170000, 2635000, 1175000), "flat_weight": 1.0},
                      {"dem": TERRAIN_TILES, "train_region": WEST, "flat_weight": 0.0,
                       "attribution": "Elevation: Terrain Tiles (SRTM: NASA; EU-DEM: © European Union, "
                                      "Copernicus Land Monitoring Service; swisstopo)"})
    dem: str = DHM25               # the DEM of the validation pass, the yardstick's
    # the crisp DEM `dem` also validated on softened to these cells (metres), as users' DEMs are soft, and
    # with `softening` (the fields of training/degrade.py's Softening) learnt from softened at random too
    softened_validation: tuple = (50, 100)
    softening: Optional[dict] = None
    validation_region: object = (2635000, 1170000, 2637000, 1175000)
    # cross-validation: `holdout` names one of `folds` bands (south to north) of `cv_region`, which is
    # then left out of training, by whole input tiles, and validated on instead of the yardstick strip
    folds: int = 3
    holdout: Optional[int] = None
    cv_region: tuple = WEST
    cell_size: float = 10.0
    input_size: int = 256
    output_size: int = 156
    # filters per level; with coarse_unet one level less (the paper: 6 levels, doubling 8 16 ... 256)
    channels: tuple = (16, 32, 32, 64, 64)
    padding: str = "replicate"     # the convolutions' padding at a tile's edges; "zeros" (the paper's) darkens flat
                                   # land near a tile's edges: a grid of tile overlaps shows on the sea
    upsampling: str = "nearest"    # 1x1 conv + nearest doubling; "transposed": the paper's
    slope_features: bool = True    # SlopeShading (see model.py); False: the paper's plain U-Net
    lights: tuple = (225, 270, 360)   # azimuths of extra fixed Lambert features (SlopeShading)
    coarse_unet: bool = True       # SlopeShading's U-Net on 2 x 2 cells, the light mix adds the detail
    detail_mix: bool = True        # detail from a learnt mix of the Lambert features (SlopeShading)
    broad_unet: bool = True        # with detail_mix: the U-Net's shading blurred to 80 m, all detail from the mix
    draw: int = 0                  # filters of the nonlinear detail stage at the output's cells (0: none; detail.py)
    draw_pointwise: bool = False   # the drawer's convolutions 1 x 1: each cell from its own features
    detail_gain: int = 0           # filters of the detail's gain per cell, adapting to the input (0: none)
    train_mix: bool = True         # False: the light mix stays at its least-squares fit
    detail_weight: float = 6.0     # weight of the band-passed (sigma 1 - 8 cells) error in the loss
    # weight of the band-energy term: local energy (sigma 4 cells) of the detail band (sigma 1 - 8) and of
    # the edge band (sigma 0.5 - 2) matched to the relief's; MSE alone shrinks detail it cannot place
    energy_weight: float = 10.0
    loss_norm: str = "mse"         # the error's norm in the first two terms: "mse" or "l1" (training/loss.py)
    max_dropout: float = 0.2       # innermost level; lighter than the paper
    weight_decay: float = 0.0      # AdamW's decoupled weight decay (0: plain Adam)
    batch_size: int = 8
    steps: int = 500
    lr: float = 1e-3
    lr_final: float = 1e-5         # cosine decay after warm-up (deviation: the paper keeps 1e-3)
    warmup_steps: int = 100
    ema_decay: float = 0.998       # validation and export use the averaged weights
    flat_tile_rate: float = 0.05   # share of samples that are artificial flat tiles
    flat_shift_rate: float = 0.1   # share of samples that are near-flat tiles shifted vertically
    transpose_rate: float = 0.5
    validate_every: int = 250      # steps between validation passes and checkpoints
    seed: int = 1
    threads: int = 2
    name: str = "neural_swisstopo_smr100"
    description: str = ("U-Net relief shading (Jenny et al. 2020) trained on swisstopo's hand-drawn "
                        "1:100,000 relief (SMR100) around Interlaken, read from DHM25 and Terrain Tiles; the "
                        "U-Net draws the broad forms, a learnt mix of Lambert shadings the detail")
    attribution: str = "Source: Federal Office of Topography swisstopo"   # the relief's; a source adds its DEM's
    license: str = ("Model: same terms as the project. Training data: swisstopo open government data, "
                    "free use including commercial, provided the source is named")

    def __post_init__(self):   # relative paths (in JSON configurations) are from the repository root
        self.sources = tuple({**source, "dem": os.path.join(ROOT, source["dem"])} for source in self.sources)
        self.dem, self.relief = (os.path.join(ROOT, path) for path in (self.dem, self.relief))

    @classmethod
    def load(cls, path=None, **overrides):
        values = {}
        if path:
            with open(path) as f:
                values = json.load(f)
            unknown = set(values) - {f.name for f in dataclasses.fields(cls)}
            if unknown:
                raise ValueError(f"{path}: unknown settings {sorted(unknown)}")
        values.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**values)

    @property
    def full_attribution(self):
        """The relief's attribution and that of every DEM source that names one."""
        parts = [self.attribution] + [source["attribution"] for source in self.sources if source.get("attribution")]
        return ". ".join(dict.fromkeys(parts))

    def to_dict(self):
        return dataclasses.asdict(self)
