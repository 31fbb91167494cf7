"""The image branch: conv blocks (flatten head) or a spatial soft-argmax (keypoint head).

There are no pretrained ResNet features here, so the branch is trained from pixels. The
flatten head (the baseline) is ``layers`` x [conv 4x4 stride 2 pad 1, BatchNorm, ReLU] with
``channels`` channels (64 -> 4 pixels), then clevr-iep's projection, a 1x1 conv to ``proj_dim``
+ ReLU, flattened (512 x 4 x 4 = 8192). The keypoint head (Levine, Finn et al. 2016) is
``layers`` 3x3 conv blocks (the first of stride 2, the others stride 1) -> a 1x1 conv to
``keypoints`` heat maps -> per map, the softmax-weighted mean (x, y) and the map's maximum, a
``3 * keypoints`` vector per frame.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from vqa.model.config import ImageConfig


def coordinate_channels(batch: int, size: int, like: Tensor) -> Tensor:
    """``(batch, 2, size, size)`` x and y in [-1, 1] (dtype and device of ``like``)."""
    ramp = torch.linspace(-1.0, 1.0, size, device=like.device, dtype=like.dtype)
    ys, xs = torch.meshgrid(ramp, ramp, indexing="ij")
    return torch.stack([xs, ys]).expand(batch, 2, size, size)


def conv_block(in_ch: int, out_ch: int) -> nn.Sequential:
    """conv 4x4 stride 2 pad 1 -> BatchNorm -> ReLU (halves the size)."""
    return nn.Sequential(
        nn.Conv2d(in_ch, out_ch, 4, stride=2, padding=1),
        nn.BatchNorm2d(out_ch),
        nn.ReLU(inplace=True),
    )


class KeypointEncoder(nn.Module):
    """Conv stack -> heat maps -> spatial soft-argmax: ``(B, C, H, W)`` -> ``(B, 3 * K)``.

    The features of map k are its softmax-weighted mean x and y (in [-1, 1], on the maps' grid)
    and its maximum; the softmax temperature is learned (initially 10).
    """

    def __init__(self, in_ch: int, channels: int, layers: int, keypoints: int) -> None:
        super().__init__()
        blocks: list[nn.Module] = []
        for i in range(layers):
            conv = nn.Conv2d(
                in_ch if i == 0 else channels, channels, 3, stride=2 if i == 0 else 1, padding=1
            )
            blocks += [conv, nn.BatchNorm2d(channels), nn.ReLU(inplace=True)]
        self.convs = nn.Sequential(*blocks)
        self.heat = nn.Conv2d(channels, keypoints, 1)
        self.temperature = nn.Parameter(torch.tensor(10.0))
        self.out_dim = 3 * keypoints

    def forward(self, x: Tensor) -> Tensor:
        maps = self.heat(self.convs(x))  # (B, K, h, w)
        size = maps.shape[-1]
        flat = maps.flatten(2)
        weights = (flat * self.temperature).softmax(dim=-1)
        grid = coordinate_channels(1, size, flat)[0].flatten(1)  # (2, h*w): x, y
        points = torch.einsum("bkp,cp->bkc", weights, grid).flatten(1)  # x0, y0, x1, y1, ...
        return torch.cat([points, flat.amax(dim=-1)], dim=1)


def build_stem(config: ImageConfig, modulated: int = 0) -> tuple[nn.Module, nn.Module, int]:
    """The image branch of ``config``: ``(stem, projection, features per frame)``.

    Args:
        config: The image part of the model's config.
        modulated: Conv blocks left out of the stem because the question modulates them (FiLM
            blocks, built by :func:`vqa.model.fusion.film_blocks`); the projection and the
            feature size still count them.

    Returns:
        The stem (prepared images -> maps, or the keypoint vector), the projection applied to
        the maps before they are flattened (``nn.Identity`` for the keypoint head or
        ``proj_dim=0``), and the size of the flattened per-frame features.
    """
    if config.head == "keypoints":
        encoder = KeypointEncoder(
            config.in_channels, config.channels, config.layers, config.keypoints
        )
        return encoder, nn.Identity(), encoder.out_dim
    channels = config.channels
    blocks = range(config.layers - modulated)
    stem = nn.Sequential(
        *(conv_block(config.in_channels if i == 0 else channels, channels) for i in blocks)
    )
    proj: nn.Module = nn.Identity()
    if config.proj_dim:
        proj = nn.Sequential(nn.Conv2d(channels, config.proj_dim, 1), nn.ReLU(inplace=True))
    spatial = config.size // 2**config.layers
    return stem, proj, (config.proj_dim or channels) * spatial * spatial
