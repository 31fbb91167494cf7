"""Names of a sweep's runs: grid values as path-safe text, ``field=value,...`` groups, seeds."""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Sequence
from typing import Any

from curiosity.errors import CommandError

_SAFE = re.compile(r"^[A-Za-z0-9._+-]+$")


def format_value(value: Any) -> str:
    """A grid value as it appears in a run name (path-safe; odd strings get a short hash)."""
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    if isinstance(value, (int, float)):
        return repr(value)
    text = value if isinstance(value, str) else json.dumps(value, sort_keys=True)
    if _SAFE.match(text) and text not in (".", ".."):
        return text
    digest = hashlib.sha1(text.encode()).hexdigest()[:6]
    slug = re.sub(r"[^A-Za-z0-9._+-]+", "_", text).strip("_.")[:24]
    return f"{slug}~{digest}"


def group_name(params: dict[str, Any]) -> str:
    """``field=value,...`` in the grid's order (``default`` for an empty grid)."""
    return ",".join(f"{k}={format_value(v)}" for k, v in params.items()) or "default"


def parse_seeds(text: str | int) -> list[int]:
    """``3`` -> [0, 1, 2]; ``0,4,7`` -> those seeds; ``5-9`` -> 5..9 inclusive.

    Raises:
        CommandError: Not a count, list or range of non-negative integers.
    """
    text = str(text).strip()
    try:
        if "," in text:
            seeds = [int(s) for s in text.split(",") if s.strip()]
        elif re.fullmatch(r"\d+-\d+", text):
            low, high = (int(s) for s in text.split("-"))
            seeds = list(range(low, high + 1))
        else:
            seeds = list(range(int(text)))
    except ValueError:
        raise CommandError(
            f"--seeds must be a count (3), a list (0,1,2) or a range (0-4), got {text!r}"
        ) from None
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise CommandError(f"--seeds {text!r}: need at least one seed, none negative or repeated")
    return seeds


Comparison = tuple[tuple[str, str], ...]
"""``((field, value), ...)``: the configuration whose probability of improvement a report gives,
over every configuration that differs from it in those fields only."""


def parse_improvement(text: str) -> Comparison:
    """``FIELD=VALUE[,FIELD=VALUE...]`` of ``--improvement``: ``method=ane``,
    ``gae=non-episodic``, or ``method=ane,questions_per_step=8`` (Ask & Explore with eight
    questions per step against every other method and every other n).

    Raises:
        CommandError: Not of that form, or a field given twice.
    """
    pairs = []
    for item in text.split(","):
        field_name, sep, value = item.strip().partition("=")
        if not sep or not field_name.strip() or not value.strip():
            raise CommandError(
                "--improvement must be FIELD=VALUE[,FIELD=VALUE...] (e.g. "
                f"method=ane), got {text!r}"
            )
        pairs.append((field_name.strip(), value.strip()))
    if len({k for k, _ in pairs}) != len(pairs):
        raise CommandError(f"--improvement names a field twice: {text!r}")
    return tuple(pairs)


Comparisons = tuple[Comparison, ...]
"""Several comparisons of one report, each with its own table (``method=ane;
method=ane,questions_per_step=8``: Ask & Explore over each other method, and eight questions per
step over every other configuration)."""


def parse_improvements(text: str) -> Comparisons:
    """``--improvement`` with one comparison or several separated by ``;``
    (:func:`parse_improvement` each).

    Raises:
        CommandError: A comparison not of the form ``FIELD=VALUE[,FIELD=VALUE...]``, none, or the
            same one twice.
    """
    parts = [part.strip() for part in text.split(";")]
    if not all(parts):
        raise CommandError(
            "--improvement must be FIELD=VALUE[,FIELD=VALUE...], several separated by ';' "
            f"(e.g. method=ane; method=ane,questions_per_step=8), got {text!r}"
        )
    comparisons = tuple(parse_improvement(part) for part in parts)
    if len(set(comparisons)) != len(comparisons):
        raise CommandError(f"--improvement gives a comparison twice: {text!r}")
    return comparisons


def as_comparisons(compare: tuple[str, str] | Comparison | Comparisons) -> Comparisons:
    """Comparisons as ``(((field, value), ...), ...)``; one comparison (``((field, value),
    ...)``) or one ``(field, value)`` pair is accepted."""
    items: Sequence[Any] = compare
    if isinstance(items[0], str) or isinstance(items[0][0], str):
        return (as_comparison(tuple(items)),)
    return tuple(as_comparison(tuple(c)) for c in items)


def as_comparison(compare: tuple[str, str] | Comparison) -> Comparison:
    """A comparison as ``((field, value), ...)``; one ``(field, value)`` pair is accepted."""
    first, *rest = compare
    if isinstance(first, str):
        return ((first, str(rest[0])),)
    return tuple((str(k), str(v)) for k, v in (first, *rest))


def parse_only(items: list[str] | None) -> dict[str, set[str]]:
    """``["rung=full,r1", "method=ane"]`` -> ``{"rung": {"full", "r1"}, "method": {"ane"}}``.

    Raises:
        CommandError: An item that is not ``FIELD=VALUE[,VALUE...]``.
    """
    only: dict[str, set[str]] = {}
    for item in items or []:
        field, sep, values = item.partition("=")
        names = {v.strip() for v in values.split(",") if v.strip()}
        if not sep or not field.strip() or not names:
            raise CommandError(f"--only takes FIELD=VALUE[,VALUE...], got {item!r}")
        only.setdefault(field.strip(), set()).update(names)
    return only


def matches(config: dict[str, Any], only: dict[str, set[str]]) -> bool:
    """Whether a run's config has one of the given values (as in run names) of every field."""
    return all(format_value(config.get(k)) in values for k, values in only.items())
