"""Reading a sweep directory for ``ane report``: its manifest and every readable run (a
missing, unfinished or corrupt run is a problem listed, never fatal), and the reference rows."""

from __future__ import annotations

import csv
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from curiosity.errors import CommandError
from curiosity.experiments import results
from curiosity.experiments.manifest import read_manifest
from curiosity.experiments.records import Run, setting_of
from curiosity.training import rundir


def _discover(sweep: Path, skip: Path) -> list[str]:
    """Names (relative paths) of the directories under ``sweep`` holding a run's files."""
    found: set[str] = set()
    for marker in (rundir.CONFIG, rundir.STATUS, rundir.METRICS):
        for path in sweep.rglob(marker):
            parent = path.parent
            rel = parent.relative_to(sweep)
            if parent == sweep or any(p.startswith(".") for p in rel.parts):
                continue
            if parent == skip or skip in parent.parents:
                continue
            if parent.name == rundir.CHECKPOINT:
                continue
            found.add(rel.as_posix())
    return sorted(found)


def _read_run(path: Path, name: str, include_unfinished: bool) -> tuple[Run | None, str | None]:
    """(run, None) or (None, what is wrong); an included unfinished run gives both."""
    if not path.is_dir():
        return None, "missing (no run directory)"
    try:
        config = rundir.read_json(path / rundir.CONFIG)
        if not isinstance(config, dict):
            raise ValueError(f"{rundir.CONFIG} is not an object")
    except (FileNotFoundError, ValueError) as error:
        return None, f"unreadable: {error}"
    try:
        status = rundir.read_json(path / rundir.STATUS)
        state = str(status.get("state", "unknown")) if isinstance(status, dict) else "unknown"
    except FileNotFoundError:
        state = "no status.json (killed, or still running)"
    except ValueError:
        state = "corrupt status.json"
    note = None
    if state != "finished":
        if not include_unfinished:
            return None, f"not finished ({state})"
        note = f"not finished ({state}), included"
    try:
        rows = rundir.read_metrics(path / rundir.METRICS)
    except FileNotFoundError:
        return None, f"no {rundir.METRICS}"
    except (OSError, ValueError, TypeError, KeyError, UnicodeDecodeError) as error:
        return None, f"corrupt {rundir.METRICS} ({type(error).__name__})"
    if not rows:
        return None, f"{rundir.METRICS} has no rows"
    if not {"timesteps", "success_rate", "ext_return_mean"} <= set(rows[0]):
        return None, f"{rundir.METRICS} lacks the timesteps, success_rate or return columns"
    metrics = {k: np.array([r.get(k, math.nan) for r in rows], dtype=float) for k in rows[0]}
    if np.isnan(metrics["timesteps"]).any() or np.any(np.diff(metrics["timesteps"]) <= 0):
        return None, f"{rundir.METRICS} has missing or unordered timesteps"
    commit, rule, meta = None, None, None
    try:
        meta = rundir.read_json(path / rundir.METADATA)
        if isinstance(meta, dict):
            commit = str(meta.get("git_commit"))
            stored_rule = meta.get(rundir.TASK_RULE)
            rule = stored_rule if isinstance(stored_rule, dict) else None
    except (FileNotFoundError, ValueError):
        pass
    learned = config.get("answers", "oracle") != "oracle"
    digest = rundir.vqa_digest(meta, config) if learned else None
    return Run(name, config, state, metrics, commit=commit, task_rule=rule, vqa_sha256=digest), note


def _kept(sweep: Path, manifest: dict[str, Any]) -> dict[str, Run | str]:
    """The runs the manifest says are kept in a results directory (the study's own, or another
    study's for a borrowed run): each run as stored there (scores and down-sampled curves), under
    this sweep's name, or what is wrong."""
    entries = {
        n: e
        for n, e in (manifest.get("runs") or {}).items()
        if isinstance(e, dict) and e.get("state") == "kept"
    }
    stores: dict[str, dict[str, Run] | str] = {}
    found: dict[str, Run | str] = {}
    for name, entry in entries.items():
        borrowed = entry.get("borrowed")
        if isinstance(borrowed, dict):  # another study's run of the same configuration
            where, stored_as = str(borrowed.get("results")), str(borrowed.get("run"))
        else:
            where, stored_as = str(manifest.get("results") or ""), name
        if where not in stores:
            try:
                stores[where] = {r.name: r for r in results.read_results(Path(where))[1]}
            except CommandError as error:
                stores[where] = str(error)
        store = stores[where]
        if isinstance(store, str):
            found[name] = f"kept in {where}, which is not readable: {store}"
        elif stored_as not in store:
            found[name] = f"kept in {where} as {stored_as}, which it no longer holds"
        else:  # under this sweep's name: a borrowed run is this study's run too
            found[name] = replace(store[stored_as], name=name)
    return found


def collect(
    sweep: Path,
    *,
    skip: Path | None = None,
    include_unfinished: bool = False,
) -> tuple[dict[str, Any], list[Run], list[dict[str, str]]]:
    """The manifest, the readable runs and the problems of a sweep directory (runs it keeps
    in a results directory are read from there, with their stored scores).

    Raises:
        CommandError: Not a sweep directory (no or a corrupt ``sweep.json``).
    """
    manifest = read_manifest(sweep)
    listed = list(manifest.get("runs") or {})
    names = listed + [n for n in _discover(sweep, skip or sweep / "report") if n not in listed]
    runs: list[Run] = []
    problems: list[dict[str, str]] = []
    kept = _kept(sweep, manifest)
    for name in names:
        if name in kept and not (sweep / name).is_dir():
            found = kept[name]
            if isinstance(found, Run):
                runs.append(found)
            else:
                problems.append({"run": name, "problem": found})
            continue
        run, problem = _read_run(sweep / name, name, include_unfinished)
        if problem:
            problems.append({"run": name, "problem": problem})
        if run is not None:
            runs.append(run)
    return manifest, runs, problems


def reference_path(sweep: Path, given: str | Path | None) -> Path | None:
    """The reference CSV of a report: ``given``, else ``reference.csv`` in or beside ``sweep``
    (None: none).

    Raises:
        CommandError: ``given`` does not exist.
    """
    if given is not None:
        path = Path(given)
        if not path.is_file():
            raise CommandError(f"--reference {path} does not exist")
        return path
    for candidate in (sweep / "reference.csv", sweep.parent / "reference.csv"):
        if candidate.is_file():
            return candidate
    return None


def read_reference(path: Path | None) -> dict[tuple[str, str], float]:
    """``(setting, policy) -> success per episode`` from an ``ane reference`` CSV (empty for
    None).

    Raises:
        CommandError: An unreadable CSV.
    """
    if path is None:
        return {}
    try:
        with path.open(newline="") as f:
            return {
                (setting_of(row), row["policy"]): float(row["success_rate"])
                for row in csv.DictReader(f)
            }
    except (OSError, KeyError, ValueError, csv.Error, UnicodeDecodeError) as error:
        raise CommandError(f"{path} is not a reference CSV of ane reference: {error}") from None
