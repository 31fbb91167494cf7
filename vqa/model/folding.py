"""BatchNorm folded into the preceding convolution, for inference (the same function)."""

from __future__ import annotations

import copy
from collections.abc import Iterable
from typing import cast

import torch
from torch import nn

from vqa.model.image import KeypointEncoder


def fold_batchnorm(block: nn.Sequential) -> nn.Sequential:
    """``conv -> BatchNorm (eval) -> ReLU`` as ``conv' -> ReLU`` (the same function)."""
    conv, norm, relu = block[0], block[1], block[2]
    assert isinstance(conv, nn.Conv2d) and isinstance(norm, nn.BatchNorm2d)
    assert norm.running_mean is not None and norm.running_var is not None  # tracked statistics
    scale = norm.weight / torch.sqrt(norm.running_var + norm.eps)
    # torch annotates these on _ConvNd as tuple[int, ...]; a Conv2d's are pairs
    kernel_size = cast("tuple[int, int]", conv.kernel_size)
    stride = cast("tuple[int, int]", conv.stride)
    padding = cast("str | tuple[int, int]", conv.padding)
    fused = nn.Conv2d(conv.in_channels, conv.out_channels, kernel_size, stride, padding, bias=True)
    with torch.no_grad():
        assert fused.bias is not None  # made with bias=True
        fused.weight.copy_(conv.weight * scale[:, None, None, None])
        bias = conv.bias if conv.bias is not None else torch.zeros_like(norm.running_mean)
        fused.bias.copy_((bias - norm.running_mean) * scale + norm.bias)
    return nn.Sequential(fused, relu)


def fold_stem(stem: nn.Module) -> nn.Module:
    """A copy of the model's conv stem (eval mode) with every BatchNorm folded into its conv."""
    stem = copy.deepcopy(stem).eval()
    if isinstance(stem, KeypointEncoder):
        convs = list(stem.convs)
        stem.convs = nn.Sequential(
            *(fold_batchnorm(nn.Sequential(*convs[i : i + 3])) for i in range(0, len(convs), 3))
        )
        return stem
    # the other stem is a Sequential of conv blocks (each a Sequential)
    return nn.Sequential(*(fold_batchnorm(b) for b in cast("Iterable[nn.Sequential]", stem)))
