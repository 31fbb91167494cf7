"""A sweep's plan: a study's grid x seeds as named runs, and what to do with each run
directory (new, skip, extend, resume, rerun; a run of another configuration is refused), and
which new runs a committed results directory already holds (kept): the study's own, by name, or
another study's, by configuration (borrowed)."""

from __future__ import annotations

import itertools
import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from curiosity.errors import CommandError
from curiosity.experiments import results
from curiosity.experiments.naming import group_name
from curiosity.experiments.presets import SWEEP_BASE, Study
from curiosity.experiments.records import Run
from curiosity.training import rundir
from curiosity.training.config import OPERATIONAL, TrainConfig, json_config

ACTIONS = ("new", "skip", "kept", "extend", "resume", "rerun", "left")
"""``kept``: no run directory, but the results directory given to the sweep holds the run
finished (:func:`kept_runs`), or another study's results directory holds the same
configuration and seed finished (:func:`borrowed_runs`); it is not trained again and reports
read it from there.
``left``: a run that ``--only`` leaves for another sitting (it stays pending)."""


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep.

    Attributes:
        name: ``group/seed=S``, also the run directory relative to the sweep directory.
        group: The configuration's name, ``field=value,...`` over the grid's fields.
        seed: The run's seed.
        params: The grid's values of this configuration.
        config: Every TrainConfig field (unresolved, validated).
    """

    name: str
    group: str
    seed: int
    params: dict[str, Any]
    config: dict[str, Any]


@dataclass(frozen=True)
class Decision:
    """What a sweep does with a run: one of ``ACTIONS``, and why.

    Attributes:
        action: One of :data:`ACTIONS`.
        reason: Why, in a few words.
        source: A borrowed run's origin: (results directory, the run's name there).
    """

    action: str
    reason: str = ""
    source: tuple[str, str] | None = None


class ConfigMismatch(CommandError):
    """A run directory holds a run of another configuration."""


def expand(
    study: Study,
    seeds: list[int],
    *,
    steps: int | None = None,
    obs: str | None = None,
    envs: int | None = None,
    vqa: str | Path | None = None,
) -> list[RunSpec]:
    """The study's runs: every grid combination x every seed.

    A run's config is, by priority: seed, grid values, the overrides given here, the study's
    base, :data:`SWEEP_BASE`, the TrainConfig defaults. ``vqa`` is the checkpoint of runs with
    learned answers; runs with ``answers="oracle"`` carry none.

    Raises:
        CommandError: A missing checkpoint, an override of a grid field, an invalid config.
    """
    overrides = {k: v for k, v in (("steps", steps), ("obs", obs), ("envs", envs)) if v is not None}
    clash = sorted(set(overrides) & set(study.fields))
    if clash:
        raise CommandError(f"--{clash[0]} sets {clash[0]}, which the grid of {study.name} varies")
    if vqa is not None:
        vqa = Path(vqa).expanduser().resolve()
        if not vqa.is_file():
            raise CommandError(f"no VQA checkpoint at {vqa}")
    elif study.needs_vqa:
        raise CommandError(
            f"the {study.name} study needs --vqa CHECKPOINT (a learned answerer "
            "trained by ane train-vqa)"
        )
    combos = [
        dict(zip(grid, values, strict=True))
        for grid in study.grids
        for values in itertools.product(*grid.values())
    ]
    runs: list[RunSpec] = []
    for params in combos:
        group = group_name(params)
        for seed in seeds:
            name = f"{group}/seed={seed}"
            data = {**SWEEP_BASE, **study.base, **overrides, **params, "seed": seed}
            if data.get("answers", "oracle") == "oracle":
                data.pop("vqa_checkpoint", None)
            elif vqa is not None:
                data["vqa_checkpoint"] = str(vqa)
            try:
                config = asdict(TrainConfig.from_dict(data))
            except (TypeError, ValueError) as error:
                raise CommandError(f"run {name}: {error}") from None
            runs.append(RunSpec(name, group, seed, params, config))
    names = [r.name for r in runs]
    if len(set(names)) != len(names):
        raise CommandError(f"two grid values of {study.name} give the same run name")
    return runs


def comparable(config: dict[str, Any], vqa_sha256: str | None = None) -> dict[str, Any]:
    """The resolved config as stored in config.json, less steps and operational fields, with
    the VQA checkpoint named by its content (``sha256:...``: ``vqa_sha256`` where the run
    recorded it, else the file's where it exists; else its path), so the same checkpoint
    matches in any clone and a retrained one at the same path does not.

    Raises:
        TypeError, ValueError: A config this version cannot read.
    """
    resolved = json_config(TrainConfig.from_dict(config).resolved())
    kept = {k: v for k, v in resolved.items() if k not in OPERATIONAL and k != "steps"}
    if kept.get("vqa_checkpoint"):
        digest = vqa_sha256 or rundir.file_sha256(kept["vqa_checkpoint"])
        if digest:
            kept["vqa_checkpoint"] = f"sha256:{digest[:16]}"
    return kept


def _differences(have: dict[str, Any], want: dict[str, Any]) -> str:
    """The first three fields on which two comparable configs differ, ``field old -> new``
    (empty: none)."""
    diff = sorted(k for k in set(have) | set(want) if have.get(k) != want.get(k))
    return ", ".join(f"{k} {have.get(k)!r} -> {want.get(k)!r}" for k in diff[:3])


def _metrics_ok(path: Path) -> bool:
    try:
        with path.open() as f:
            header = f.readline().strip().split(",")
    except OSError:
        return False
    return "timesteps" in header and "success_rate" in header


def inspect_run(run_dir: Path, config: dict[str, Any]) -> Decision:
    """What to do with the run directory of a run planned with ``config``.

    Raises:
        ConfigMismatch: The directory holds a run of another configuration (or more steps).
    """
    if not run_dir.is_dir() or not any(run_dir.iterdir()):
        return Decision("new")
    try:
        stored = rundir.read_json(run_dir / rundir.CONFIG)
        if not isinstance(stored, dict):
            raise ValueError(f"{rundir.CONFIG} is not an object")
    except (FileNotFoundError, ValueError) as error:
        return Decision("rerun", str(error))
    try:
        have = comparable(stored, rundir.vqa_sha256(run_dir, stored))
    except (TypeError, ValueError) as error:
        raise ConfigMismatch(
            f"{run_dir} holds a run this version cannot read ({error}); use "
            "another --out or remove it"
        ) from None
    what = _differences(have, comparable(config))
    stored_steps = int(stored.get("steps", 0))
    if what or stored_steps > config["steps"]:
        what = what or f"steps {stored_steps} -> {config['steps']}"
        raise ConfigMismatch(
            f"{run_dir} was trained with another configuration ({what}); use "
            "another --out or remove that run directory"
        )
    change = rundir.rule_change(run_dir, str(config["task"]), str(config["rung"]))
    if change:
        raise ConfigMismatch(
            f"{run_dir} was trained under another task rule ({change}); use "
            "another --out or remove that run directory"
        )
    has_checkpoint = (run_dir / rundir.CHECKPOINT / rundir.CHECKPOINT_MARKER).is_file()
    metrics_ok = _metrics_ok(run_dir / rundir.METRICS)
    try:
        status = rundir.read_json(run_dir / rundir.STATUS)
        state = status.get("state") if isinstance(status, dict) else None
        reason = f"status {state}"
    except FileNotFoundError:
        status, state, reason = {}, None, f"no {rundir.STATUS} (killed?)"
    except ValueError:
        status, state, reason = {}, None, f"corrupt {rundir.STATUS}"
    if state == "finished":
        missing = [f for f in (rundir.METRICS, rundir.POLICY) if not (run_dir / f).is_file()]
        if not missing and metrics_ok:
            if int(status.get("timesteps", 0)) >= config["steps"]:
                return Decision("skip", "finished")
            if has_checkpoint:
                return Decision("extend", f"finished at {status.get('timesteps')} steps")
            return Decision("rerun", f"finished at {status.get('timesteps')} steps, no checkpoint")
        reason = f"finished but {', '.join(missing) or 'metrics.csv unreadable'}"
    elif not metrics_ok:
        reason += ", no readable metrics.csv"
    if has_checkpoint and metrics_ok:
        return Decision("resume", reason)
    return Decision("rerun", reason + ("" if has_checkpoint else ", no checkpoint"))


def kept_runs(results_dir: Path, runs: list[RunSpec]) -> dict[str, Decision]:
    """The planned runs that a results directory (``ane report --export``) holds finished.

    A run is kept when the results directory has a row of the same name whose stored config
    matches the planned one (less operational fields), at the planned steps, and whose curve
    reaches them; a row with fewer steps, or a partial curve (``--include-unfinished``), is
    trained again (an exported curve cannot be continued).

    Raises:
        CommandError: An unreadable results directory.
        ConfigMismatch: A row of the same name from another configuration, or trained under
            another version's thresholds for its rung.
    """
    if not results.is_results_dir(results_dir):
        raise CommandError(
            f"--results {results_dir} is not a results directory (no "
            f"{results.RUNS}: ane report --export writes one)"
        )
    _, stored = results.read_results(results_dir)
    by_name = {r.name: r for r in stored}
    kept: dict[str, Decision] = {}
    for spec in runs:
        row = by_name.get(spec.name)
        if row is None:
            continue
        try:
            have = comparable(row.config, row.vqa_sha256)
        except (TypeError, ValueError) as error:
            raise ConfigMismatch(
                f"{results_dir} holds run {spec.name} in a form this version cannot read ({error})"
            ) from None
        what = _differences(have, comparable(spec.config))
        if what:
            raise ConfigMismatch(
                f"{results_dir} holds run {spec.name} of another configuration "
                f"({what}); give another --results or none"
            )
        change = _rule_change(row, spec.config)
        if change:
            raise ConfigMismatch(
                f"{results_dir} holds run {spec.name} trained under another "
                f"task rule ({change}); give another --results"
            )
        stored_steps = int(row.config.get("steps", 0))
        if stored_steps > spec.config["steps"]:
            raise ConfigMismatch(
                f"{results_dir} holds run {spec.name} at {stored_steps} steps, "
                f"more than the {spec.config['steps']} planned"
            )
        if _finished_at(row, spec.config["steps"]):
            kept[spec.name] = Decision("kept", f"finished in {results_dir}")
    return kept


def _rule_change(row: Run, config: dict[str, Any]) -> str | None:
    """How the task rule a stored row recorded differs from this version's rule for the planned
    config's task and rung (None: the same, or a row that recorded none)."""
    from curiosity.env.tasks import task_rule_change

    return task_rule_change(row.task_rule, str(config["task"]), str(config["rung"]))


def _finished_at(row: Run, steps: int) -> bool:
    """Whether a stored results row is a run finished at exactly ``steps`` (not a partial
    export)."""
    return int(row.config.get("steps", 0)) == steps and row.metrics["timesteps"][-1] >= steps


def borrowed_runs(results_dirs: list[Path], runs: list[RunSpec]) -> dict[str, Decision]:
    """The planned runs that other studies' results directories hold, under any name.

    A run is borrowed when a stored row has the same config (less operational fields; the
    seed included) at the planned steps and a curve that reaches them: the same configuration
    trained once serves every study that plans it (Ask & Explore with one-hop questions, one
    per step and ground-truth answers is a run of the sparsity, complexity, density and vqa
    studies). Rows this version cannot read, of other configurations, or trained under another
    version's thresholds for their rung are not borrowed; the first directory holding a run lends
    it.

    Raises:
        CommandError: A path that is not a results directory, or unreadable.
    """
    lenders: dict[str, tuple[str, Run]] = {}
    for path in results_dirs:
        where = str(path)
        if not results.is_results_dir(path):
            raise CommandError(
                f"--borrow {where} is not a results directory (no "
                f"{results.RUNS}: ane report --export writes one)"
            )
        _, stored = results.read_results(path)
        for row in stored:
            steps = int(row.config.get("steps", 0))
            if not _finished_at(row, steps):
                continue  # a partial export
            try:
                key = json.dumps([comparable(row.config, row.vqa_sha256), steps], sort_keys=True)
            except (TypeError, ValueError):
                continue  # a row of an older version: not borrowed
            lenders.setdefault(key, (where, row))
    borrowed: dict[str, Decision] = {}
    for spec in runs:
        key = json.dumps([comparable(spec.config), spec.config["steps"]], sort_keys=True)
        if key not in lenders:
            continue
        where, row = lenders[key]
        if _rule_change(row, spec.config):
            continue  # trained under another version's rule for its rung
        borrowed[spec.name] = Decision(
            "kept", f"borrowed from {where} ({row.name})", source=(where, row.name)
        )
    return borrowed
