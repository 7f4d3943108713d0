"""Gaussian bands of an image: the detail a cartographer draws (sigma 1 - 8 cells, as the yardstick's
r_detail) and the edge band of crests and gullies (sigma 0.5 - 2), shared by the network and its loss."""
import math

import torch
import torch.nn.functional as F

DETAIL_SIGMAS = (1, 8)   # cells: the band of the yardstick's r_detail, the detail a cartographer draws
EDGE_SIGMAS = (0.5, 2)   # cells: the yardstick's edge_energy band, crests and gullies
TRUNCATE = 3             # Gaussian kernels reach 3 sigma
DETAIL_REACH = TRUNCATE * max(DETAIL_SIGMAS)   # cells a band-pass sees beyond each cell


def gaussian(sigma):
    radius = math.ceil(TRUNCATE * sigma)   # whole cells either side: the kernel stays centred
    x = torch.arange(-radius, radius + 1, dtype=torch.float32)
    k = torch.exp(-x * x / (2 * sigma * sigma))
    return k / k.sum()


def blur(image, sigma, same=True):
    """Gaussian blur; `same`: zero-padded to the input's size, else only the cells it fully sees."""
    k = gaussian(sigma).to(image, non_blocking=True)   # a blocking copy to a GPU would wait for its queue
    pad = len(k) // 2 if same else 0
    return F.conv2d(F.conv2d(image, k.view(1, 1, 1, -1), padding=(0, pad)), k.view(1, 1, -1, 1), padding=(pad, 0))


def bandpass(image, same=True, sigmas=DETAIL_SIGMAS):
    """Gaussian of sigma 1 minus sigma 8 cells (as the yardstick's r_detail). Without `same`, the
    result covers the input less DETAIL_REACH cells on each side."""
    fine, broad = (blur(image, sigma, same) for sigma in sigmas)
    trim = (fine.shape[-1] - broad.shape[-1]) // 2
    return fine - broad if same else fine[..., trim:-trim, trim:-trim] - broad
