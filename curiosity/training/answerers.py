"""Answer sources for Ask & Explore, by name: ``oracle`` (the ground-truth labelling function)
built in; learned ones registered by other packages under the ``ane.answerers`` entry-point
group (``vqa`` by the ``vqa`` package), each a callable ``(checkpoint, **options) -> Answerer``.
This is how the learned answerer reaches training without ``curiosity`` importing ``vqa``."""

from __future__ import annotations

from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any

from curiosity.lang.answerer import Answerer, GroundTruthAnswerer


def registered() -> dict[str, Callable[..., Answerer]]:
    """Learned answer sources registered as plugins."""
    return {ep.name: ep.load() for ep in entry_points(group="ane.answerers")}


def make_answerer(
    name: str, checkpoint: str | None = None, *, cache_size: int = 256, **options: Any
) -> Answerer:
    """Build the answer source ``name`` (``cache_size`` is the oracle's compile cache;
    ``options`` go to a plugin).

    Raises:
        ValueError: Unknown name, or a learned source without a checkpoint.
    """
    if name == "oracle":
        return GroundTruthAnswerer(cache_size=int(cache_size))
    plugins = registered()
    if name not in plugins:
        raise ValueError(f"unknown answer source {name!r}; available: oracle, {', '.join(plugins)}")
    if checkpoint is None:
        raise ValueError(f"answer source {name!r} needs a checkpoint")
    return plugins[name](checkpoint, **options)
