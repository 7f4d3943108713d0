"""Training settings: the defaults train the shipped model; a JSON file overrides any of them."""
import dataclasses
import json
import os
from dataclasses import dataclass

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
INTERLAKEN = os.path.join(ROOT, "..", "shared", "data", "interlaken")


@dataclass
class Config:
    dem: str = os.path.join(INTERLAKEN, "dem_dhm25_25m.tif")
    relief: str = os.path.join(INTERLAKEN, "relief_smr100_5m.tif")
    train_region: object = (2628750, 1170000, 2635000, 1175000)   # bbox or WKT, DEM CRS (EPSG:2056)
    validation_region: object = (2635000, 1170000, 2637000, 1175000)
    cell_size: float = 10.0
    input_size: int = 256
    output_size: int = 156
    # filters per level; with coarse_unet one level less (the paper: 6 levels, doubling 8 16 ... 256)
    channels: tuple = (16, 32, 32, 64, 64)
    upsampling: str = "nearest"    # 1x1 conv + nearest doubling; "transposed": the paper's
    slope_features: bool = True    # SlopeShading (see model.py); False: the paper's plain U-Net
    lights: tuple = (225, 270, 360)   # azimuths of extra fixed Lambert features (SlopeShading)
    coarse_unet: bool = True       # SlopeShading's U-Net on 2 x 2 cells, the light mix adds the detail
    detail_mix: bool = True        # detail from a learnt mix of the Lambert features (SlopeShading)
    train_mix: bool = True         # False: the light mix stays at its least-squares fit
    detail_weight: float = 6.0     # weight of the band-passed (sigma 1 - 8 cells) error in the loss
    max_dropout: float = 0.2       # innermost level; lighter than the paper
    batch_size: int = 8
    steps: int = 750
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
                        "1:100,000 relief (SMR100) and DHM25 around Interlaken")
    attribution: str = "Source: Federal Office of Topography swisstopo"
    license: str = ("Model: same terms as the project. Training data: swisstopo open government data, "
                    "free use including commercial, provided the source is named")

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

    def to_dict(self):
        return dataclasses.asdict(self)
