"""A sweep directory's manifest (``sweep.json``: study, seeds, steps, each run's state) and
its lock (:func:`curiosity.io.lock.exclusive`)."""

from __future__ import annotations

import contextlib
import datetime as dt
from collections.abc import Callable, Collection, Iterator
from pathlib import Path
from typing import Any

from curiosity.errors import CommandError
from curiosity.experiments.plan import RunSpec
from curiosity.experiments.presets import Study, merged_grid
from curiosity.io.lock import LockedError, exclusive
from curiosity.training import rundir

MANIFEST = "sweep.json"
KIND = "ane-sweep"
LOCK = ".sweep.lock"
STOP = ".sweep.stop"
"""Made by an interrupted sweep: a run that a worker picks up after it is not started."""


def now() -> str:
    """The time, as the manifest records it (UTC, ISO 8601, in seconds)."""
    return dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")


def read_manifest(out: Path) -> dict[str, Any]:
    """The manifest of a sweep directory.

    Raises:
        CommandError: Not a sweep directory, or its manifest is corrupt.
    """
    path = out / MANIFEST
    if out.exists() and not out.is_dir():
        raise CommandError(f"{out} is a file, not a sweep directory (give the --out of ane sweep)")
    if not out.is_dir():
        raise CommandError(f"{out} does not exist")
    try:
        data = rundir.read_json(path)
    except FileNotFoundError:
        raise CommandError(f"{out} is not a sweep directory (no {MANIFEST})") from None
    except ValueError as error:
        raise CommandError(str(error)) from None
    if not isinstance(data, dict) or data.get("kind") != KIND:
        raise CommandError(f"{path} is not the manifest of an ane sweep")
    return data


@contextlib.contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold the sweep directory's lock (one sweep at a time per directory).

    Raises:
        CommandError: Another sweep holds it.
    """
    with contextlib.ExitStack() as stack:
        try:
            stack.enter_context(exclusive(out / LOCK, f"sweep directory {out}"))
        except LockedError:
            raise CommandError(f"another sweep is running in {out}") from None
        yield


def previous_manifest(
    out: Path, study: Study, log: Callable[[str], None], groups: Collection[str] = ()
) -> dict[str, Any]:
    """The manifest ``out`` holds ({} for none).

    A directory without one is accepted when it is empty, or when it holds nothing but
    directories named as this study's configurations (``groups``): run directories copied from
    another sweep (the sparsity study's into ``sparsity-long``'s), which the plan then checks
    one by one (another configuration refused, fewer steps extended).

    Raises:
        CommandError: ``out`` is a file, holds anything else, or another study's sweep.
    """
    if not out.exists():
        return {}
    if not out.is_dir():
        raise CommandError(f"--out {out} is not a directory")
    if not (out / MANIFEST).exists():
        entries = [p for p in out.iterdir() if p.name not in (LOCK, STOP)]
        if any(not p.is_dir() or p.name not in groups for p in entries):
            raise CommandError(
                f"{out} exists and is not a sweep directory (no {MANIFEST}) nor "
                f"holds only run directories of {study.name}'s configurations; "
                "use a new or empty --out"
            )
        if entries:
            log(
                f"{out}: no {MANIFEST}; planning the run directories of {len(entries)} "
                f"configurations found there"
            )
        return {}
    try:
        previous = read_manifest(out)
    except CommandError as error:
        log(f"warning: {error}; writing a new manifest (runs are checked one by one)")
        return {}
    if previous.get("preset") != study.name:
        raise CommandError(
            f"{out} holds the sweep {previous.get('preset')!r}, not "
            f"{study.name!r}; use another --out"
        )
    return previous


def runs_vqa(runs: list[RunSpec]) -> str | None:
    """The VQA checkpoint the runs use (None: oracle answers only)."""
    return next((r.config["vqa_checkpoint"] for r in runs if r.config.get("vqa_checkpoint")), None)


def run_entry(
    entry: dict[str, Any],
    run: RunSpec,
    action: str,
    out: Path,
    source: tuple[str, str] | None = None,
) -> dict[str, Any]:
    """A run's entry of the manifest, over what ``entry`` recorded: its group, seed, params and
    planned ``action``; ``pending``, or ``finished`` (with its steps and wall time) for a run
    skipped as done, ``kept`` for one kept from the results; ``borrowed`` from ``source``
    (results directory, run name) for a run of another study's results.

    Raises:
        CommandError: A skipped run whose status is not readable.
    """
    entry = dict(entry)
    entry.update(
        group=run.group,
        seed=run.seed,
        params=run.params,
        action=action,
        state="pending",
        error=None,
    )
    if action == "skip":
        status = rundir.read_json(out / run.name / rundir.STATUS)
        entry.update(
            state="finished", timesteps=status.get("timesteps"), wall_s=status.get("wall_s")
        )
    elif action == "kept":
        entry.update(state="kept", timesteps=run.config["steps"])
    if source is not None:  # borrowed from another study's results: where, and as what
        entry["borrowed"] = {"results": source[0], "run": source[1]}
    else:
        entry.pop("borrowed", None)
    return entry


def new_manifest(
    study: Study,
    seeds: list[int],
    runs: list[RunSpec],
    plan: dict[str, str],
    previous: dict[str, Any],
    out: Path,
    *,
    overrides: dict[str, Any],
    backend: str,
    results: Path | None = None,
    sources: dict[str, tuple[str, str]] | None = None,
) -> dict[str, Any]:
    """The manifest of a sweep about to run: the study, the plan of each run (``plan``: its
    action, ``sources``: a borrowed run's origin) over what ``previous`` recorded.

    Args:
        study: The study.
        seeds: Its seeds.
        runs: Its runs.
        plan: Each run's action (:data:`curiosity.experiments.plan.ACTIONS`).
        previous: The manifest the sweep directory holds ({} for none).
        out: The sweep directory.
        overrides: The sweep's overrides of the study (steps, obs, envs, VQA checkpoint).
        backend: ``local`` or ``ray``.
        results: The results directory the sweep keeps runs from (``--results``).
        sources: Borrowed runs: (results directory, the run's name there).
    """
    entries = dict(previous.get("runs", {}))
    for r in runs:
        source = (sources or {}).get(r.name)
        entries[r.name] = run_entry(entries.get(r.name, {}), r, plan[r.name], out, source)
    return {
        "kind": KIND,
        "version": 1,
        "preset": study.name,
        "study": study.to_json(),
        "fields": list(merged_grid(study.grid)),  # the grid's field order (keys get sorted)
        "seeds": seeds,
        "steps": runs[0].config["steps"],
        "overrides": overrides,
        "backend": backend,
        "created": previous.get("created", now()),
        "updated": now(),
        "results": str(results) if results is not None else None,
        "runs": entries,
    }
