"""Scenes of the language layer: object centres plus per-object attributes.

The default world holds five large rubber spheres, one per colour, always in the fixed object
order red, blue, green, purple, cyan (indices 0..4).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from curiosity.world import OBJECT_COLORS, OBJECT_MATERIAL, OBJECT_SHAPE, OBJECT_SIZE

COLORS: tuple[str, ...] = OBJECT_COLORS
"""The colours of the default world, in object order (:data:`curiosity.world.OBJECT_COLORS`)."""

ATTRIBUTES: tuple[str, ...] = ("color", "material", "shape", "size")
"""The attributes a filter node may test."""

WILDCARD_SHAPE = "thing"
"""The shape value that matches every object ("thing"/"object" in text)."""


@dataclass(frozen=True)
class ObjectAttributes:
    """The fixed, non-geometric attributes of one object."""

    color: str
    shape: str = OBJECT_SHAPE
    size: str = OBJECT_SIZE
    material: str = OBJECT_MATERIAL


DEFAULT_OBJECTS: tuple[ObjectAttributes, ...] = tuple(ObjectAttributes(c) for c in COLORS)
"""The five objects of the default world, in object order."""


def attribute_matches(obj: ObjectAttributes, attribute: str, value: str) -> bool:
    """Whether ``obj`` passes ``filter_<attribute>[value]``.

    The shape value ``"thing"`` matches every object; every other value matches by equality
    (so ``"metal"`` or ``"cube"`` match nothing in the default world).

    Raises:
        ValueError: If ``attribute`` is not one of :data:`ATTRIBUTES`.
    """
    if attribute not in ATTRIBUTES:
        raise ValueError(f"unknown attribute {attribute!r}; expected one of {ATTRIBUTES}")
    if attribute == "shape" and value == WILDCARD_SHAPE:
        return True
    return bool(getattr(obj, attribute) == value)


def validate_positions(positions: ArrayLike, *, batched: bool) -> NDArray[np.float64]:
    """Convert centres to a float64 array and check their shape and values.

    Args:
        positions: ``(N, 2|3)`` centres, or ``(B, N, 2|3)`` when ``batched``.
        batched: Whether a leading batch axis is expected.

    Returns:
        The centres as a float64 array (not copied when already float64).

    Raises:
        ValueError: On a wrong shape, a non-numeric input or non-finite values.
    """
    try:
        arr = np.asarray(positions, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"positions must be numeric, got {type(positions).__name__}") from error
    ndim = 3 if batched else 2
    expected = "(B, N, 2|3)" if batched else "(N, 2|3)"
    if arr.ndim != ndim or arr.shape[-1] not in (2, 3):
        raise ValueError(f"positions must have shape {expected}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("positions must be finite (found NaN or inf)")
    return arr


@dataclass(frozen=True, eq=False)
class Scene:
    """Object centres with their attributes.

    Attributes:
        positions: ``(N, 3)`` centres, or ``(N, 2)`` meaning z = 0 for every object. Stored as a
            read-only float64 copy.
        objects: One :class:`ObjectAttributes` per row of ``positions``.

    Scenes compare by identity (they hold an array).

    Raises:
        ValueError: On a bad shape, non-finite centres or a length mismatch with ``objects``.
    """

    positions: NDArray[np.float64]
    objects: tuple[ObjectAttributes, ...] = DEFAULT_OBJECTS

    def __post_init__(self) -> None:
        arr = np.array(validate_positions(self.positions, batched=False), copy=True)
        arr.flags.writeable = False
        objects = tuple(self.objects)
        if not all(isinstance(o, ObjectAttributes) for o in objects):
            raise ValueError("objects must be ObjectAttributes instances")
        if len(objects) != arr.shape[0]:
            raise ValueError(
                f"scene has {arr.shape[0]} positions but {len(objects)} object attribute entries"
            )
        object.__setattr__(self, "positions", arr)
        object.__setattr__(self, "objects", objects)

    @property
    def num_objects(self) -> int:
        """The number of objects N."""
        return len(self.objects)

    @cached_property
    def coordinates(self) -> tuple[tuple[float, ...], ...]:
        """The centres as plain Python floats, one tuple per object (for scalar code)."""
        return tuple(tuple(float(v) for v in row) for row in self.positions)
