"""Glimpse refinement of the predicted positions: a second look at each object, up close.

The position head reads the whole frame through the keypoint stem and is right to about 0.6-0.8
cm (a third of a pixel at 64 x 64); the flip targets need about half that. The refiner takes
each object's predicted table position, projects it into the frame through the camera's fixed
plane homography (:func:`curiosity.env.render.plane_homography`, stored in the model's config),
samples a ``size`` x ``size`` patch of the input frame around it at one-pixel spacing
(bilinear, so the patch moves with the estimate by fractions of a pixel), and regresses the
correction from the patch: a small conv net on the patch, then an MLP that also sees which
object it looks for (its colour is how it tells the object from a neighbour in the patch) and
where the patch is (the local scale of the perspective). The correction's last layer starts at
zero, so an untrained refiner returns the coarse positions.

The patches are translation-equivariant in a way the whole-frame head is not: the same
displacement of a sphere from the patch centre looks the same anywhere on the table, so the
net learns one sub-pixel regression instead of one per place.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn


class GlimpseRefiner(nn.Module):
    """Coarse table positions + the frame -> refined table positions.

    Args:
        size: Side of each patch in input pixels (odd).
        objects: Objects per frame.
        homography: The 3 x 3 plane homography, row-major (9 numbers).
        image_size: The input frames' side in pixels.
        channels: Channels of the patch convs.
        hidden: Hidden size of the MLP.
    """

    homography: Tensor
    offsets: Tensor
    identity: Tensor

    def __init__(
        self,
        size: int,
        objects: int,
        homography: Sequence[float],
        image_size: int,
        channels: int = 16,
        hidden: int = 128,
    ) -> None:
        super().__init__()
        if size < 3 or size % 2 == 0:
            raise ValueError(f"the glimpse size must be odd and at least 3, got {size}")
        if len(homography) != 9:
            raise ValueError(f"the homography needs 9 numbers, got {len(homography)}")
        self.size, self.objects = int(size), int(objects)
        self.register_buffer(
            "homography",
            torch.tensor(list(homography), dtype=torch.float32).view(3, 3),
            persistent=False,
        )
        step = 2.0 / image_size  # one input pixel in normalised coordinates
        ramp = (torch.arange(size, dtype=torch.float32) - (size - 1) / 2) * step
        ys, xs = torch.meshgrid(ramp, ramp, indexing="ij")
        self.register_buffer("offsets", torch.stack([xs, ys], -1), persistent=False)
        self.register_buffer("identity", torch.eye(objects), persistent=False)
        self.convs = nn.Sequential(
            nn.Conv2d(3, channels, 3, padding=1),
            nn.ReLU(inplace=True),
            nn.Conv2d(channels, channels, 3, padding=1),
            nn.ReLU(inplace=True),
            nn.Conv2d(channels, 2 * channels, 3, stride=2, padding=1),
            nn.ReLU(inplace=True),
        )
        reduced = (size + 1) // 2
        self.mlp = nn.Sequential(
            nn.Linear(2 * channels * reduced * reduced + objects + 2, hidden),
            nn.ReLU(inplace=True),
            nn.Linear(hidden, 2),
        )
        last = self.mlp[-1]
        assert isinstance(last, nn.Linear)
        nn.init.zeros_(last.weight)
        nn.init.zeros_(last.bias)

    def centres(self, positions: Tensor) -> Tensor:
        """``(B, 2 * objects)`` table positions -> ``(B, objects, 2)`` normalised image
        coordinates."""
        xy = positions.view(positions.shape[0], self.objects, 2)
        ones = torch.ones_like(xy[..., :1])
        projected = torch.cat([xy, ones], -1) @ self.homography.t()
        return projected[..., :2] / projected[..., 2:].clamp_min(1e-6)

    def glimpses(self, images: Tensor, centres: Tensor) -> Tensor:
        """``(B, objects, 3, size, size)`` patches of ``(B, C, H, W)`` frames (first three
        channels) around ``(B, objects, 2)`` normalised centres (zeros outside the frame)."""
        b, k, s = images.shape[0], self.objects, self.size
        grid = centres[:, :, None, None, :] + self.offsets  # (B, K, s, s, 2)
        patches = F.grid_sample(
            images[:, :3],
            grid.reshape(b, k * s, s, 2),
            mode="bilinear",
            padding_mode="zeros",
            align_corners=False,
        )
        return patches.view(b, 3, k, s, s).transpose(1, 2)

    def forward(self, images: Tensor, positions: Tensor) -> Tensor:
        """Refined ``(B, 2 * objects)`` positions (the coarse ones plus a learned correction)
        from prepared ``(B, C, H, W)`` frames (RGB in [0, 1] first)."""
        b, k, s = images.shape[0], self.objects, self.size
        positions = positions.float()
        centres = self.centres(positions)
        patches = self.glimpses(images.float(), centres).reshape(b * k, 3, s, s)
        features = self.convs(patches).flatten(1)
        who = self.identity.expand(b, k, k).reshape(b * k, k)
        delta = self.mlp(torch.cat([features, who, centres.reshape(b * k, 2)], 1))
        return positions + delta.view(b, 2 * k)
