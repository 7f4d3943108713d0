"""The U-Net of Jenny et al. (2020), §3.1: elevation tile in, shading tile out.

Five 2x max-pool steps down and five transposed-convolution steps up, two 3x3 convolutions
with ReLU per level, skip connections, dropout at every level rising towards the innermost,
He initialisation. Deviation from the paper: BatchNorm after every convolution (without it
this small pair trained into dead ReLUs and flat tones; at export it folds into the conv).
"""
import torch
import torch.nn as nn

LEVELS = 5   # pooling steps: input sides must be multiples of 2**5 = 32


def conv_block(c_in, c_out, dropout):
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, padding=1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True),
        nn.Conv2d(c_out, c_out, 3, padding=1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True),
        nn.Dropout(dropout))


class UNet(nn.Module):
    def __init__(self, width=8, max_dropout=0.2):
        super().__init__()
        channels = [width * 2 ** i for i in range(LEVELS + 1)]            # 8, 16, ... 256
        rates = [max_dropout * (i + 1) / (LEVELS + 1) for i in range(LEVELS + 1)]
        self.down = nn.ModuleList()
        c_prev = 1
        for c, p in zip(channels, rates):
            self.down.append(conv_block(c_prev, c, p))
            c_prev = c
        self.up = nn.ModuleList(nn.ConvTranspose2d(c, c // 2, 2, stride=2) for c in reversed(channels[1:]))
        self.merge = nn.ModuleList(conv_block(c, c // 2, p)
                                   for c, p in zip(reversed(channels[1:]), reversed(rates[:-1])))
        self.head = nn.Conv2d(width, 1, 1)
        for m in self.modules():
            if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d)):
                nn.init.kaiming_normal_(m.weight, nonlinearity="relu")   # He et al.
                if m.bias is not None:
                    nn.init.zeros_(m.bias)
        nn.init.constant_(self.head.bias, 0.5)   # start at mid grey, not black

    def forward(self, x):
        """Unclipped shading of the whole tile (the loss sees it before clipping, so gradients
        do not vanish for values beyond [0, 1]; `Shader` clips)."""
        skips = []
        for i, block in enumerate(self.down):
            x = block(x if i == 0 else nn.functional.max_pool2d(x, 2))
            skips.append(x)
        for up, merge, skip in zip(self.up, self.merge, reversed(skips[:-1])):
            x = merge(torch.cat([up(x), skip], dim=1))
        return self.head(x)


class Shader(nn.Module):
    """What the ONNX model contains: the U-Net, the central crop and the clip to [0, 1]."""

    def __init__(self, unet, border):
        super().__init__()
        self.unet, self.border = unet, border

    def forward(self, elevation):
        b = self.border
        return self.unet(elevation)[..., b:-b, b:-b].clamp(0.0, 1.0)
