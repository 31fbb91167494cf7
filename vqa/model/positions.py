"""The auxiliary position head: per-frame image features -> the objects' table (x, y)."""

from __future__ import annotations

from collections.abc import Sequence

from torch import nn


def position_head(in_dim: int, hidden: Sequence[int], outputs: int) -> nn.Module:
    """``Linear(in_dim, outputs)`` without hidden sizes, else an MLP with ReLU between layers."""
    if not hidden:
        return nn.Linear(in_dim, outputs)
    dims = [in_dim, *hidden]
    layers: list[nn.Module] = []
    for a, b in zip(dims, dims[1:], strict=False):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers, nn.Linear(dims[-1], outputs))
