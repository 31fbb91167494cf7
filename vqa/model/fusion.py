"""Where the question meets the image: FiLM conv blocks, and the classifier MLP.

``concat`` (the baseline): ``MLP([q; image])``, whose first layer, a Linear on the
concatenation, is computed as ``W_q q + (W_img image)[row_image] + b`` so that the large image
half runs once per frame, not once per row. ``product`` replaces that sum by the Hadamard
product ``(W_q q + b_q) * (W_img image + b_img)`` (low-rank bilinear pooling, Kim et al. 2017),
so the question can select image features multiplicatively. ``film`` lets the question modulate
the last ``film_layers`` conv blocks (FiLM: per-channel scale and shift after BatchNorm); the
earlier blocks stay shared by all the questions of a frame, and the classifier is the
``concat`` one.

:class:`FusionMLP`'s halves (:meth:`~FusionMLP.question_half`, :meth:`~FusionMLP.image_half`,
:meth:`~FusionMLP.combine`, :meth:`~FusionMLP.output`) are what both the training forward pass
and the B frames x Q questions inference (:mod:`vqa.model.inference`) call.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn

from vqa.model.config import ImageConfig


class FiLMBlock(nn.Module):
    """conv 4x4 stride 2 -> BatchNorm (no affine) -> ``gamma * x + beta`` per row -> ReLU."""

    def __init__(self, in_ch: int, out_ch: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(in_ch, out_ch, 4, stride=2, padding=1)
        self.norm = nn.BatchNorm2d(out_ch, affine=False)

    def forward(self, x: Tensor, gamma: Tensor, beta: Tensor) -> Tensor:
        x = self.norm(self.conv(x))
        return torch.relu((1 + gamma[:, :, None, None]) * x + beta[:, :, None, None])


def film_blocks(image: ImageConfig, count: int) -> nn.ModuleList:
    """The last ``count`` conv blocks of the image branch, as FiLM blocks (empty for 0)."""
    first = image.layers - count  # index of the first modulated block in the conv stack
    return nn.ModuleList(
        FiLMBlock(image.in_channels if first + i == 0 else image.channels, image.channels)
        for i in range(count)
    )


def film_generator(q_dim: int, channels: int, count: int) -> nn.Linear | None:
    """The Linear from the question state to ``(gamma, beta)`` of ``count`` FiLM blocks,
    initialised to zero (the model starts as the plain conv stack); None for 0 blocks."""
    if not count:
        return None
    linear = nn.Linear(q_dim, 2 * channels * count)
    nn.init.zeros_(linear.weight)
    nn.init.zeros_(linear.bias)
    return linear


class FusionMLP(nn.Module):
    """``MLP([q; image])`` with the first layer split: ``W_q q + (W_img image)[row_image] + b``.

    Mathematically the Linear on the concatenation (initialised with its fan-in), but the image
    half is computed once per frame instead of once per row. With ``product`` the first layer is
    ``(W_q q + b_q) * (W_img image + b_img)[row_image]`` instead (each Linear with PyTorch's
    default init).
    """

    def __init__(
        self,
        q_dim: int,
        image_dim: int,
        fc_dims: Sequence[int],
        num_answers: int,
        dropout: float = 0.0,
        product: bool = False,
    ) -> None:
        super().__init__()
        dims = list(fc_dims)
        first = dims[0] if dims else num_answers
        self.product = product
        self.q_proj = nn.Linear(q_dim, first)
        self.image_proj = nn.Linear(image_dim, first, bias=product)
        if not product:
            bound = 1.0 / (q_dim + image_dim) ** 0.5  # nn.Linear's init, fan-in q_dim + image_dim
            for weight in (self.q_proj.weight, self.q_proj.bias, self.image_proj.weight):
                nn.init.uniform_(weight, -bound, bound)
        self.dropout = nn.Dropout(dropout) if dropout > 0 else nn.Identity()
        layers: list[nn.Module] = []
        for a, b in zip(dims, dims[1:] + [num_answers], strict=True):
            layers += [nn.ReLU(), self.dropout, nn.Linear(a, b)] if dims else []
        self.rest = nn.Sequential(*layers)

    def question_half(self, q: Tensor) -> Tensor:
        """The question's part of the first layer: ``W_q q + b_q``, ``(R, first)``."""
        return self.q_proj(self.dropout(q))

    def image_half(self, image: Tensor) -> Tensor:
        """The image's part of the first layer: ``W_img image (+ b_img)``, one row per frame."""
        return self.image_proj(self.dropout(image))

    def combine(self, q_part: Tensor, image_part: Tensor) -> Tensor:
        """The first layer's output from its halves (broadcast): their sum, or product."""
        return q_part * image_part if self.product else q_part + image_part

    def output(self, hidden: Tensor) -> Tensor:
        """The layers after the first: ``(..., first)`` -> ``(..., num_answers)`` logits."""
        return self.rest(hidden)

    def forward(self, q: Tensor, image: Tensor, row_image: Tensor) -> Tensor:
        """Logits of row r = question ``q[r]`` on frame ``image[row_image[r]]``."""
        q_part = self.question_half(q)
        image_part = self.image_half(image)[row_image]
        return self.output(self.combine(q_part, image_part))
