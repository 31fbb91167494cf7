"""Pictures people would rather look at than numbers: frame grids with captions."""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray


def filmstrip(
    frames: Sequence[NDArray[np.uint8]],
    captions: Sequence[str],
    path: str | Path,
    *,
    title: str = "",
    columns: int = 7,
) -> Path:
    """Save frames in a grid with a caption under each (PNG, written atomically).

    Args:
        frames: (H, W, 3) uint8 frames.
        captions: One caption per frame.
        path: Destination PNG.
        title: Figure title.
        columns: Frames per row.

    Returns:
        The path written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from curiosity.io import atomic_output

    if len(frames) != len(captions):
        raise ValueError("one caption per frame is needed")
    columns = max(1, min(columns, len(frames)))
    rows = math.ceil(len(frames) / columns)
    wrapped = [textwrap.fill(c, width=34) for c in captions]
    lines = max((w.count("\n") + 1 for w in wrapped), default=1)
    cell_h = 2.0 + 0.13 * lines
    fig, axes = plt.subplots(
        rows, columns, figsize=(2.2 * columns, cell_h * rows + 0.5), squeeze=False
    )
    for ax in axes.flat:
        ax.axis("off")
    for ax, frame, caption in zip(axes.flat, frames, wrapped, strict=False):
        ax.imshow(frame, interpolation="nearest")
        ax.text(0.5, -0.03, caption, transform=ax.transAxes, ha="center", va="top", fontsize=6)
    if title:
        fig.suptitle(title, fontsize=8, wrap=True)
    fig.tight_layout()
    path = Path(path)
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path
