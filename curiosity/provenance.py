"""What every artefact records about where it came from: versions, git commit, host, time."""

from __future__ import annotations

import datetime as _dt
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any

_REPO = Path(__file__).resolve().parent.parent


def git_commit(repo: Path = _REPO) -> str:
    """The checkout's commit (with ``-dirty`` if it has uncommitted changes), or ``"unknown"``."""
    try:
        commit = subprocess.run(
            ["git", "-C", str(repo), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{commit}-dirty" if dirty else commit


LOADED_COMMIT = git_commit()
"""The checkout's commit when this module was imported: the code this process runs. A sweep's
fork server imports it with the training code (``curiosity.experiments.local.PRELOAD``) and every
run forks from there, so a run records the commit of the code it ran even if the checkout moved
on after the sweep started (which the runs would not see)."""


def versions() -> dict[str, str]:
    """Versions of Python and of the libraries that shape results (read from package metadata,
    so nothing heavy is imported)."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for name in (
        "ask-and-explore",
        "numpy",
        "mujoco",
        "gymnasium",
        "torch",
        "stable-baselines3",
        "h5py",
    ):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            continue
    return out


def provenance(**extra: Any) -> dict[str, Any]:
    """A JSON-ready record: versions, git commit, host, UTC time, command line, plus ``extra``."""
    record: dict[str, Any] = {
        "versions": versions(),
        "git_commit": LOADED_COMMIT,
        "host": platform.node(),
        "platform": platform.platform(),
        "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "command": sys.argv,
    }
    record.update(extra)
    return record
