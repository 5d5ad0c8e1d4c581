"""The learned segmentation stage: a class-agnostic network that sees depth alone and marks
which pixels are goods and where one object ends and the next begins.

Cairn cuts the objects out of its two maps itself (perception/learned.rs): the pixels that are
goods and on no boundary fall into connected cores, and every other goods pixel joins the
nearest core. So touching objects come apart wherever the network sees a seam, and a face with
holes stays whole because the network marks the holes as goods too.

The input is the one Cairn computes (`features`), at half the working resolution:
  0: 1 where the pixel has a return,
  1: depth minus the frame's median depth, in quarter metres,
  2, 3: the surface's slope along x and y (depth change per metre sideways), clipped to +-4
     and divided by 4. Slope, unlike the depth step per pixel, is the same on any camera at
     any distance and resolution.
"""

import numpy as np
import torch
from torch import nn

CHANNELS = 4
DEPTH_SPREAD = 0.25
SLOPE_LIMIT = 4.0


def features(z, focal):
    """The network's input for depth `z` (metres, 0 = no return, H x W) seen with a focal
    length of `focal` pixels at this resolution: 4 x H x W float32."""
    valid = z > 0
    out = np.zeros((CHANNELS,) + z.shape, np.float32)
    if not valid.any():
        return out
    median = float(np.median(z[valid]))
    out[0] = valid
    out[1] = np.where(valid, (z - median) / DEPTH_SPREAD, 0.0)
    safe = np.where(valid, z, 1.0)
    for channel, axis in ((2, 1), (3, 0)):
        ahead = np.roll(z, -1, axis)
        behind = np.roll(z, 1, axis)
        ok = valid & (ahead > 0) & (behind > 0)
        edge = [slice(None)] * 2
        for end in (0, -1):
            edge[axis] = end
            ok[tuple(edge)] = False
        slope = (ahead - behind) * 0.5 * focal / safe
        out[channel] = np.where(ok, np.clip(slope, -SLOPE_LIMIT, SLOPE_LIMIT) / SLOPE_LIMIT, 0.0)
    return out


BOUNDARY_REACH = 2


def targets(labels):
    """Goods and boundary maps of an instance label image (0 = not an object): a goods pixel is
    on a boundary when a pixel within BOUNDARY_REACH of it (a 5 x 5 window) carries another
    label. A boundary band four pixels wide between two objects is one the network can draw
    without gaps, and a single missing pixel no longer lets two objects' cores meet."""
    goods = labels > 0
    r = BOUNDARY_REACH
    padded = np.pad(labels, r, mode="edge")
    h, w = labels.shape
    boundary = np.zeros_like(goods)
    for dy in range(2 * r + 1):
        for dx in range(2 * r + 1):
            boundary |= padded[dy : dy + h, dx : dx + w] != labels
    return goods, boundary & goods


def block(cin, cout):
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, padding=1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
        nn.Conv2d(cout, cout, 3, padding=1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


def merge(cin, cout):
    """A decoder step: a 1x1 mix of the upsampled and skipped features, then a 3x3 conv."""
    return nn.Sequential(
        nn.Conv2d(cin, cout, 1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
        nn.Conv2d(cout, cout, 3, padding=1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


class SegmentNet(nn.Module):
    """A small U-Net: about a billion multiply-adds per 320 x 240 frame, counted layer by
    layer, small enough for two CPU cores. Inputs must be a multiple of 16 on each side."""

    def __init__(self, width=1.0):
        super().__init__()
        c = [max(4, int(round(n * width))) for n in (16, 24, 48, 64, 96)]
        self.stem = nn.Sequential(
            nn.Conv2d(CHANNELS, c[0], 3, padding=1, bias=False),
            nn.BatchNorm2d(c[0]),
            nn.ReLU(inplace=True),
        )
        self.down = nn.ModuleList(block(c[i], c[i + 1]) for i in range(4))
        self.up = nn.ModuleList(merge(c[i + 1] + c[i], c[i]) for i in range(4))
        self.head = nn.Conv2d(c[0], 2, 1)

    def forward(self, x):
        skips = [self.stem(x)]
        for step in self.down:
            skips.append(step(nn.functional.max_pool2d(skips[-1], 2)))
        y = skips.pop()
        for step in reversed(self.up):
            skip = skips.pop()
            y = nn.functional.interpolate(y, scale_factor=2.0, mode="nearest")
            y = step(torch.cat([y, skip], 1))
        return self.head(y)
