"""The collapse network: a two-branch encoder-decoder in the spirit of paper 000 III-A.

A depth branch and a target-mask branch are encoded separately, their codes concatenated, and a
decoder with skip connections from both branches at every scale produces the per-pixel collapse
logit. Paper 000 uses VGG16 for the depth branch; Cairn's branch is a small trained-from-scratch
encoder instead, because the model must run in a few milliseconds on two CPU cores, and a
depth image of boxes has little use for ImageNet's textures. The decoder stops at half
resolution and is upsampled bilinearly: the labels are whole objects, and the last
full-resolution convolutions were the most expensive layers for the least gain. Inside the
decoder, features are upsampled by nearest neighbour before each convolution: with bilinear
upsampling there, one pass took about 7.3 ms in tract against 5.1 ms (same machine, same run).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


def conv(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


class Encoder(nn.Module):
    """Four stages, each halving the resolution; returns every stage's features."""

    def __init__(self, widths: tuple[int, ...], double: bool):
        super().__init__()
        stages = []
        cin = 1
        for w in widths:
            layers = [conv(cin, w, stride=2)]
            if double:
                layers.append(conv(w, w))
            stages.append(nn.Sequential(*layers))
            cin = w
        self.stages = nn.ModuleList(stages)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        out = []
        for stage in self.stages:
            x = stage(x)
            out.append(x)
        return out


def scaled(widths: tuple[int, ...], factor: float) -> tuple[int, ...]:
    return tuple(max(4, 4 * round(w * factor / 4)) for w in widths)


class CollapseNet(nn.Module):
    DEPTH_WIDTHS = (16, 32, 48, 64)
    MASK_WIDTHS = (8, 16, 16, 16)
    DECODER_WIDTHS = (48, 24, 16)

    def __init__(self, width: float = 1.0):
        """`width` scales every layer (rounded to a multiple of 4): the trade between accuracy
        and milliseconds per heatmap on the robot cell's CPU."""
        super().__init__()
        d, m, up = (scaled(w, width) for w in
                    (self.DEPTH_WIDTHS, self.MASK_WIDTHS, self.DECODER_WIDTHS))
        self.depth = Encoder(d, double=True)
        self.mask = Encoder(m, double=False)
        self.bottleneck = conv(d[3] + m[3], d[3])
        self.up = nn.ModuleList(
            [
                conv(d[3] + d[2] + m[2], up[0]),
                conv(up[0] + d[1] + m[1], up[1]),
                conv(up[1] + d[0] + m[0], up[2]),
            ]
        )
        self.head = nn.Conv2d(up[2], 1, 1)

    def forward(self, depth: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """Logits at input resolution; `depth` and `target` are (N, 1, S, S)."""
        ds = self.depth(depth)
        ms = self.mask(target)
        x = self.bottleneck(torch.cat([ds[3], ms[3]], 1))
        for i, block in enumerate(self.up):
            skip = 2 - i
            x = F.interpolate(x, scale_factor=2.0, mode="nearest")
            x = block(torch.cat([x, ds[skip], ms[skip]], 1))
        x = self.head(x)
        return F.interpolate(x, scale_factor=2.0, mode="bilinear", align_corners=False)


class Exported(nn.Module):
    """What ships: probabilities instead of logits, shifted so that the operating threshold
    chosen on the validation split falls at 0.5.

    The focal loss with alpha_1 = 0.25 weighs the rare collapsing pixels down, and the network
    learns to give them probabilities well under 0.5 (on validation the best threshold lies near
    0.3). Everything downstream reads a heatmap at 0.5, as the papers do; subtracting
    logit(threshold) before the sigmoid moves the operating point there without changing the
    order of any two pixels."""

    def __init__(self, net: CollapseNet, threshold: float = 0.5):
        super().__init__()
        self.net = net
        self.shift = math.log(threshold / (1.0 - threshold))

    def forward(self, depth: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.net(depth, target) - self.shift)


def focal_loss(logits: torch.Tensor, label: torch.Tensor, alpha1: float = 0.25,
               alpha0: float = 0.75, gamma: float = 2.0) -> torch.Tensor:
    """Paper 000 eq. 1, L = -alpha_y (1 - y)^gamma log(y), with y the probability given to the
    true class, averaged over pixels; computed from logits for numerical stability."""
    log_p1 = F.logsigmoid(logits)
    log_p0 = F.logsigmoid(-logits)
    log_y = torch.where(label > 0.5, log_p1, log_p0)
    y = log_y.exp()
    alpha = torch.where(label > 0.5, torch.full_like(y, alpha1), torch.full_like(y, alpha0))
    return (-alpha * (1.0 - y) ** gamma * log_y).mean()


def focal_loss_prob(prob: torch.Tensor, label: torch.Tensor, weight: torch.Tensor,
                    alpha1: float = 0.25, alpha0: float = 0.75,
                    gamma: float = 2.0) -> torch.Tensor:
    """Eq. 1 on probabilities rather than logits, for the per-object means (`object_pooled`):
    summed over the pixels where `weight` is 1 and divided by all pixels, so that it is on the
    scale of `focal_loss`."""
    prob = prob.clamp(1e-6, 1.0 - 1e-6)
    positive = label > 0.5
    y = torch.where(positive, prob, 1.0 - prob)
    alpha = torch.where(positive, torch.full_like(y, alpha1), torch.full_like(y, alpha0))
    return (-alpha * (1.0 - y) ** gamma * y.log() * weight).sum() / weight.numel()


def object_pooled(prob: torch.Tensor, instances: torch.Tensor,
                  target: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Each pixel given the mean of `prob` over its object, as Cairn's predictor answers
    (input.rs, `per_object_mean`), and a 0/1 weight that is 1 on the objects other than the
    target. All tensors (N, 1, S, S); `instances` holds object ids."""
    n = prob.shape[0]
    ids = instances.long()
    groups = int(ids.max()) + 1
    flat = (ids + torch.arange(n, device=ids.device).view(n, 1, 1, 1) * groups).view(-1)
    sums = torch.zeros(n * groups, device=prob.device, dtype=prob.dtype)
    sums.index_add_(0, flat, prob.reshape(-1))
    counts = torch.zeros(n * groups, device=prob.device, dtype=prob.dtype)
    counts.index_add_(0, flat, torch.ones_like(prob).reshape(-1))
    pooled = (sums / counts.clamp(min=1.0))[flat].view_as(prob)
    weight = ((ids > 0) & (target < 0.5)).to(prob.dtype)
    return pooled, weight


def parameters(net: nn.Module) -> int:
    return sum(p.numel() for p in net.parameters())
