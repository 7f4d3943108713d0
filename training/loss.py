"""The training loss: what a shading is asked to match of the manual relief."""
import torch

from relief_shading_plugin.core.errors import ShadingError
from training.bands import DETAIL_REACH, DETAIL_SIGMAS, EDGE_SIGMAS, bandpass, blur


NORMS = {"mse": torch.square, "l1": torch.abs}


class ShadingLoss:
    """Weighted MSE over the central crop plus `detail_weight` times the weighted MSE of the
    band-passed images there (Gaussian of sigma 1 minus sigma 8 cells, as the yardstick's r_detail).
    Deviation from the paper: plain MSE is ruled by the broad tones and lets the network blur the
    detail that a cartographer draws; the band-pass is taken on the whole tile, so the crop has no
    edge effects. The weights leave out cells whose target is not to be learnt (see Sampler).

    With `energy_weight`, also the squared difference of local band energies (`band_energy`): a
    least-squares fit carries only r times the relief's detail, and this term asks for all of it,
    placed by the terms above.

    `norm` "l1": absolute instead of squared errors in the first two terms; MSE is minimised by the
    conditional mean, which blurs what cannot be placed exactly, L1 by the median."""

    def __init__(self, geometry, detail_weight, energy_weight=0.0, norm="mse"):
        if norm not in NORMS:
            raise ShadingError(f"The loss norm must be one of {sorted(NORMS)}, not {norm!r}.")
        self.geometry, self.weight, self.energy_weight = geometry, detail_weight, energy_weight
        self.error = NORMS[norm]
        if detail_weight and geometry.border < DETAIL_REACH:
            raise ShadingError(f"The detail loss needs a tile border of at least {DETAIL_REACH} cells, "
                               f"not {geometry.border}: make input_size - output_size larger.")

    def __call__(self, prediction, target, weight=None):
        crop = self.geometry.crop
        weight = torch.ones_like(target) if weight is None else weight
        w = crop(weight)
        norm = w.mean().clamp_min(1e-6)
        loss = (w * self.error(crop(prediction) - crop(target))).mean() / norm
        if self.weight:
            o, b = self.geometry.output_size, self.geometry.border - DETAIL_REACH
            detail = bandpass(prediction - target, same=False)[..., b:b + o, b:b + o]
            loss = loss + self.weight * (w * self.error(detail)).mean() / norm
        if self.energy_weight:
            for sigmas in (DETAIL_SIGMAS, EDGE_SIGMAS):
                gap = crop(band_energy(prediction, sigmas) - band_energy(target, sigmas))
                loss = loss + self.energy_weight * (w * gap.square()).mean() / norm
        return loss


ENERGY_WINDOW = 4   # cells: sigma of the neighbourhood whose band energy is matched


def band_energy(image, sigmas):
    """Local RMS of a band-passed image: how much contrast of that band a neighbourhood holds."""
    return (blur(bandpass(image, sigmas=sigmas).square(), ENERGY_WINDOW) + 1e-6).sqrt()
