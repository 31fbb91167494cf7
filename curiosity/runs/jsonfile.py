"""A run's JSON files (config, metadata, status): written atomically, read with one-line
errors."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from curiosity.errors import InputError, NoSuchFileError
from curiosity.io import atomic_output


def write_json(path: Path, data: Any, *, sort_keys: bool = True) -> None:
    """Write ``data`` as indented JSON (values JSON does not hold as their ``str``) atomically.

    Args:
        path: The file.
        data: What to write.
        sort_keys: Sort the keys of objects (False: keep their order).
    """
    text = json.dumps(data, indent=2, sort_keys=sort_keys, default=str) + "\n"
    with atomic_output(path) as tmp:
        tmp.write_text(text)


def read_json(path: Path) -> Any:
    """Read JSON with a one-line error for a missing or broken file.

    Raises:
        FileNotFoundError: No such file.
        ValueError: The file is not valid JSON.
    """
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise NoSuchFileError(f"missing {path}") from None
    except json.JSONDecodeError as error:
        raise InputError(f"{path} is not valid JSON: {error.msg}") from None
    except UnicodeDecodeError as error:
        raise InputError(f"{path} is not valid JSON: not UTF-8 text (byte {error.start})") from None
