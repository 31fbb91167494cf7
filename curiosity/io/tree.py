"""Nested state (dicts, lists, tuples, numbers, strings, numpy arrays, torch tensors) as a JSON
file plus an ``.npz`` of its arrays: nothing in either is executable, so reading a file that
someone else wrote cannot run code (unlike a pickle).

Arrays and tensors go into the ``.npz`` (read with ``allow_pickle=False``) and are referenced
from the JSON by name; tuples, dicts with non-string keys and tensors are tagged so that
:func:`load_tree` gives back the same types. Torch is imported only if a tensor is written or
read.
"""

from __future__ import annotations

import json
import zipfile
import zlib
from pathlib import Path
from typing import Any, cast

import numpy as np

from curiosity.io.atomic import atomic_output

FORMAT = "ane-tree/1"


class TreeError(ValueError):
    """A tree file is missing, corrupt or of another format."""


def save_tree(path: str | Path, tree: Any) -> None:
    """Write ``tree`` to ``PATH.json`` and ``PATH.npz`` (each atomically).

    Raises:
        TypeError: For a value of a type the format does not hold.
    """
    path = Path(path)
    arrays: dict[str, np.ndarray] = {}
    document = {"format": FORMAT, "tree": _encode(tree, arrays)}
    with atomic_output(path.with_suffix(".npz")) as tmp:
        with tmp.open("wb") as f:
            # as dict[str, Any]: mypy reads a str-keyed ** argument as maybe allow_pickle=
            np.savez(f, **cast("dict[str, Any]", arrays))
    with atomic_output(path.with_suffix(".json")) as tmp:
        tmp.write_text(json.dumps(document), encoding="utf-8")


def load_tree(path: str | Path) -> Any:
    """Read what :func:`save_tree` wrote.

    Raises:
        TreeError: A file is missing, unreadable, of another format, or references an array
            it does not hold.
    """
    path = Path(path)
    for suffix in (".json", ".npz"):
        if not path.with_suffix(suffix).is_file():
            raise TreeError(f"{path.with_suffix(suffix)} is missing")
    try:
        document = json.loads(path.with_suffix(".json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:  # JSONDecodeError, UnicodeDecodeError
        raise TreeError(f"{path.with_suffix('.json')} is corrupt: {_first_line(error)}") from None
    try:
        with np.load(path.with_suffix(".npz"), allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as error:
        raise TreeError(f"{path.with_suffix('.npz')} is corrupt: {_first_line(error)}") from None
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        raise TreeError(f"{path}.json is not a {FORMAT} file")
    try:
        return _decode(document.get("tree"), arrays)
    except (TypeError, ValueError, AttributeError) as error:  # a JSON of the wrong shape
        raise TreeError(f"{path}.json is corrupt: {_first_line(error)}") from None


def _first_line(error: BaseException) -> str:
    text = " ".join(str(error).split()) or type(error).__name__
    return f"{type(error).__name__}: {text}"[:300]


def _encode(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, float)):
        return value
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        if value.dtype == object:
            raise TypeError("object arrays cannot be saved")
        name = f"a{len(arrays)}"
        arrays[name] = value
        return {"__array__": name}
    if type(value).__module__.startswith("torch") and hasattr(value, "detach"):
        name = f"a{len(arrays)}"
        arrays[name] = value.detach().cpu().numpy()
        return {"__tensor__": name}
    if isinstance(value, tuple):
        return {"__tuple__": [_encode(v, arrays) for v in value]}
    if isinstance(value, list):
        return [_encode(v, arrays) for v in value]
    if isinstance(value, dict):
        if all(isinstance(k, str) and not k.startswith("__") for k in value):
            return {k: _encode(v, arrays) for k, v in value.items()}
        return {"__items__": [[_encode(k, arrays), _encode(v, arrays)] for k, v in value.items()]}
    raise TypeError(f"cannot save a {type(value).__name__} in a tree")


def _decode(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    if isinstance(value, list):
        return [_decode(v, arrays) for v in value]
    if not isinstance(value, dict):
        return value
    if len(value) == 1:
        ((tag, inner),) = value.items()
        if tag in ("__array__", "__tensor__"):
            if inner not in arrays:
                raise TreeError(f"the tree references a missing array {inner!r}")
            if tag == "__array__":
                return arrays[inner]
            import torch

            return torch.from_numpy(np.array(arrays[inner]))
        if tag == "__tuple__":
            return tuple(_decode(v, arrays) for v in inner)
        if tag == "__items__":
            return {_decode(k, arrays): _decode(v, arrays) for k, v in inner}
    return {k: _decode(v, arrays) for k, v in value.items()}
