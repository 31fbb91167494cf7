"""What every artefact records about where it came from: versions, git commit, host, processor,
time."""

from __future__ import annotations

import datetime as _dt
import os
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


def cpu(cpuinfo: Path = Path("/proc/cpuinfo")) -> dict[str, Any]:
    """The processor a result was computed on: its model, its widest vector instructions and its
    cores.

    Runs are bitwise reproducible on one machine; runs of one seed made in two sessions here
    drifted apart after tens of thousands of steps, presumably because MKL and torch pick their
    kernels by processor (docs/training.md, "Reproducibility"). Recording the processor says
    which runs can be expected to agree bit for bit.

    Args:
        cpuinfo: Linux's processor description; elsewhere only ``platform.processor()`` is known.

    Returns:
        ``{"model", "id", "vector", "cores"}``: ``id`` is vendor, family/model/stepping
        (``AuthenticAMD 25/1/1``); ``vector`` is ``avx512``, ``avx2``, ``avx``, ``other`` or
        ``unknown`` (nothing to read it from).
    """
    fields: dict[str, str] = {}
    try:
        text = cpuinfo.read_text(errors="replace")
    except OSError:
        text = ""
    for line in text.splitlines():
        key, sep, value = line.partition(":")
        if not sep and fields:  # the first processor's block ends at its blank line
            break
        fields.setdefault(key.strip(), value.strip())
    numbers = "/".join(fields[k] for k in ("cpu family", "model", "stepping") if k in fields)
    ident = " ".join(part for part in (fields.get("vendor_id", ""), numbers) if part)
    if "flags" not in fields:
        vector = "unknown"
    else:
        flags = set(fields["flags"].split())
        widest = (("avx512", "avx512f"), ("avx2", "avx2"), ("avx", "avx"))  # (name, its flag)
        vector = next((name for name, flag in widest if flag in flags), "other")
    return {
        "model": fields.get("model name") or platform.processor() or "unknown",
        "id": ident or "unknown",
        "vector": vector,
        "cores": os.cpu_count(),
    }


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity mask where the platform has one, else every
    core), which is what a pool of workers or a benchmark's floors should count."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def provenance(**extra: Any) -> dict[str, Any]:
    """A JSON-ready record: versions, git commit, host, UTC time, command line, plus ``extra``."""
    record: dict[str, Any] = {
        "versions": versions(),
        "git_commit": LOADED_COMMIT,
        "host": platform.node(),
        "platform": platform.platform(),
        "cpu": cpu(),
        "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "command": sys.argv,
    }
    record.update(extra)
    return record
