"""Sweeps: a study's grid x seeds as named runs, trained in parallel and resumable.

Layout of a sweep directory::

    OUT/sweep.json                      the manifest: study, seeds, steps, each run's state
    OUT/task=goal,method=ane/seed=0/    a run directory of ``ane train`` (config.json, ...)
    OUT/task=goal,method=ane/seed=1/    ...

Every run is decided from its own directory, so a sweep can be rerun at any time:

* no directory (or an empty one): trained;
* ``status.json`` says finished (with its metrics and policy) at the planned steps: skipped;
* finished, but fewer steps than now planned: continued from its checkpoint (``extend``);
* anything else -- status failed, interrupted or running, no ``status.json`` (a killed run), a
  missing or corrupt file: reported, then continued from its checkpoint (``resume``) when it has
  one and its metrics are readable, else trained again from scratch (``rerun``);
* a run trained with a different configuration (other than the steps and operational fields such
  as threads) is refused: the sweep stops before anything runs;
* with ``results`` (a results directory of ``ane report --export``, e.g. committed in
  ``docs/results/STUDY``): a run with no directory that the results hold finished, with the same
  configuration and steps, is ``kept``: not trained, and ``ane report OUT`` reads it from there.
  This is how a study too long for one sitting goes on in another clone: commit the export,
  then rerun the sweep with ``results`` and export again (the export holds every run);
* with ``borrow`` (other studies' results directories): a run with no directory that one of them
  holds finished with the same configuration, seed and steps, under any name, is ``kept`` too
  (borrowed): one configuration is trained once for every study that plans it;
* with ``only`` (``FIELD=VALUE[,VALUE]`` items): runs of other values are ``left`` for another
  sitting.

Runs execute seed by seed (``order="seed"``, the default: every configuration's seed 0, then
seed 1, ...: a sitting cut short leaves every configuration with the same seeds) or
configuration by configuration (``order="config"``: every seed of the first configuration,
then of the next: a sitting cut short leaves whole configurations finished, and their
comparisons decided, before the next starts), in fresh processes (a spawn-context
process pool, one run per process) or as Ray tasks
(:mod:`curiosity.experiments.ray_backend`); both call :func:`execute_run`.
"""

from __future__ import annotations

import contextlib
import functools
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from curiosity.errors import CommandError
from curiosity.experiments.local import TRACEBACK, OnResult, execute_run, failed_result, run_local
from curiosity.experiments.manifest import (
    KIND,
    LOCK,
    MANIFEST,
    STOP,
    locked,
    new_manifest,
    now,
    previous_manifest,
    read_manifest,
    runs_vqa,
)
from curiosity.experiments.naming import (
    format_value,
    group_name,
    matches,
    parse_only,
    parse_seeds,
)
from curiosity.experiments.plan import (
    ACTIONS,
    ConfigMismatch,
    Decision,
    RunSpec,
    borrowed_runs,
    expand,
    inspect_run,
    kept_runs,
)
from curiosity.experiments.presets import Study, resolve_study
from curiosity.experiments.ray_backend import preflight, run_ray
from curiosity.training import rundir
from curiosity.training.config import Observation

__all__ = [
    "ACTIONS",
    "KIND",
    "LOCK",
    "MANIFEST",
    "STOP",
    "TRACEBACK",
    "ConfigMismatch",
    "Decision",
    "OnResult",
    "RunSpec",
    "SweepOptions",
    "borrowed_runs",
    "execute_run",
    "expand",
    "failed_result",
    "format_value",
    "group_name",
    "inspect_run",
    "kept_runs",
    "parse_seeds",
    "read_manifest",
    "run_local",
    "run_sweep",
    "runs_vqa",
]


SweepOrder = Literal["seed", "config"]
"""The order a sweep trains its runs in: seed by seed, or configuration by configuration."""


@dataclass(frozen=True, kw_only=True)
class SweepOptions:
    """A sweep: its study and seeds, where its runs go and how they run (``ane sweep``'s flags,
    :mod:`curiosity.commands.sweep`).

    Attributes:
        study: A preset (:data:`curiosity.experiments.presets.PRESETS`) or a grid file.
        seeds: The seeds: a count (3: seeds 0-2), a list (0,1,2) or a range (0-4).
        steps: Environment steps of every run (none: the grid's base, else ane train's 100000).
        out: The sweep directory, e.g. data/sweeps/sparsity.
        jobs: Runs in parallel (local: none is 1; with ``--ray local``: the local Ray's CPUs,
            none is all).
        ray: Run as Ray tasks: auto (this node's cluster), HOST:6379 / ray://HOST:10001, or
            local (start one here); none: in local processes.
        obs: Observations of every run (none: the study's base, else pixels).
        envs: Parallel envs per run (none: the study's base, else 8).
        vqa: VQA checkpoint for runs with learned answers.
        results: A results directory of this study (ane report --export, e.g.
            docs/results/sparsity): runs it holds finished with the same config are kept, not
            trained again.
        borrow: Other studies' results directories (repeatable; e.g. docs/results/sparsity):
            runs they hold finished with a planned run's configuration, seed and steps are kept
            from there, under this study's names, not trained again.
        only: Train only the runs with these values (FIELD=VALUE[,VALUE], repeatable, all must
            hold; e.g. rung=full,r1): the rest are left for another sitting.
        order: The order runs train in: seed (every configuration's seed 0, then seed 1, ...:
            a sitting cut short is balanced) or config (every seed of one configuration, then of
            the next: whole configurations finish first).
        dry_run: Print the plan, run nothing.
        progress: Show a progress bar (--no-progress: no progress bar).
    """

    study: str
    seeds: str | Sequence[int] = "3"
    steps: int | None = None
    out: str | Path
    jobs: int | None = None
    ray: str | None = None
    obs: Observation | None = None
    envs: int | None = None
    vqa: str | Path | None = None
    results: str | Path | None = None
    borrow: tuple[str | Path, ...] = ()
    only: tuple[str, ...] = ()
    order: SweepOrder = "seed"
    dry_run: bool = False
    progress: bool = True


@dataclass(frozen=True)
class _Sweep:
    """A sweep's inputs, resolved and checked: what it plans, before any run directory is read."""

    study: Study
    seeds: list[int]
    out: Path
    runs: list[RunSpec]
    only: dict[str, set[str]]
    kept: dict[str, Decision]
    results: Path | None
    previous: dict[str, Any]
    order: SweepOrder

    def ordered(self) -> list[RunSpec]:
        """The runs in the order they train (:attr:`SweepOptions.order`)."""
        if self.order == "seed":
            return sorted(self.runs, key=lambda r: r.seed)
        groups = list(dict.fromkeys(r.group for r in self.runs))
        return sorted(self.runs, key=lambda r: (groups.index(r.group), r.seed))


def _to_stderr(text: str) -> None:
    print(text, file=sys.stderr)


def _resolve(options: SweepOptions, log: Callable[[str], None]) -> _Sweep:
    """The study, seeds and runs of the options, and the runs that results directories hold.

    Raises:
        CommandError: A bad study, seeds, ``only`` or results directory; an ``out`` that is not
            this study's sweep directory.
    """
    study = resolve_study(options.study)
    seeds = parse_seeds(options.seeds) if isinstance(options.seeds, str) else list(options.seeds)
    only = parse_only(list(options.only))
    out = Path(options.out).expanduser().resolve()
    runs = expand(
        study, seeds, steps=options.steps, obs=options.obs, envs=options.envs, vqa=options.vqa
    )
    given = options.results
    results = Path(given).expanduser().resolve() if given is not None else None
    kept = kept_runs(results, runs) if results is not None else {}
    lent = borrowed_runs([Path(b).expanduser().resolve() for b in options.borrow], runs)
    kept.update({n: d for n, d in lent.items() if n not in kept})
    if only:
        _check_only(only, runs, study)
    previous = previous_manifest(out, study, log, {r.group for r in runs})
    return _Sweep(study, seeds, out, runs, only, kept, results, previous, options.order)


def _check_only(only: dict[str, set[str]], runs: list[RunSpec], study: Study) -> None:
    """Refuse an ``only`` of a field no config has, or that selects no run."""
    unknown = sorted(set(only) - set(runs[0].config))
    if unknown:
        raise CommandError(f"--only {unknown[0]}: not a field of ane train's configuration")
    if not any(matches(r.config, only) for r in runs):
        wanted = " ".join(f"{k}={','.join(sorted(v))}" for k, v in only.items())
        raise CommandError(f"--only {wanted} selects no run of {study.name}")


def _decide(sweep: _Sweep) -> dict[str, Decision]:
    """What to do with each run: from its directory, the results that hold it, and ``only``."""
    decisions = {r.name: inspect_run(sweep.out / r.name, r.config) for r in sweep.runs}
    decisions.update({n: d for n, d in sweep.kept.items() if decisions[n].action == "new"})
    if sweep.only:
        decisions.update(
            {
                r.name: Decision("left", "not selected by --only")
                for r in sweep.runs
                if not matches(r.config, sweep.only)
                and decisions[r.name].action not in ("skip", "kept")
            }
        )
    return decisions


def _log_plan(
    sweep: _Sweep, decisions: dict[str, Decision], log: Callable[[str], None]
) -> dict[str, str]:
    """Log why runs are taken up again and how many runs get each action; the plan, in the
    order the runs train."""
    plan = {r.name: decisions[r.name].action for r in sweep.ordered()}
    for name, d in decisions.items():
        if d.action in ("resume", "rerun", "extend") and d.reason:
            log(f"{name}: {d.reason}; {d.action}")
    counts = {a: sum(1 for v in plan.values() if v == a) for a in ACTIONS}
    runs, seeds = len(sweep.runs), len(sweep.seeds)
    log(
        f"sweep {sweep.study.name}: {runs} runs ({runs // seeds} configurations x "
        f"{seeds} seeds) into {sweep.out}: " + ", ".join(f"{n} {a}" for a, n in counts.items() if n)
    )
    return plan


def _start_manifest(
    sweep: _Sweep, options: SweepOptions, decisions: dict[str, Decision]
) -> dict[str, Any]:
    """The manifest of the sweep about to run."""
    overrides = {
        "steps": options.steps,
        "obs": options.obs,
        "envs": options.envs,
        "vqa_checkpoint": runs_vqa(sweep.runs),
    }
    return new_manifest(
        sweep.study,
        sweep.seeds,
        sweep.runs,
        {name: d.action for name, d in decisions.items()},
        sweep.previous,
        sweep.out,
        overrides=overrides,
        backend=f"ray {options.ray}" if options.ray else f"local, {options.jobs or 1} jobs",
        results=sweep.results,
        sources={name: d.source for name, d in decisions.items() if d.source is not None},
    )


def run_sweep(options: SweepOptions, *, log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Plan, check and run a sweep into ``options.out``.

    Args:
        options: The study, its seeds, the sweep directory and how the runs run.
        log: Where one-line messages go (default: stderr).

    Returns:
        ``{"out", "plan": {name: action}, "results": {name: result}, "counts": {state: n}}``.

    Raises:
        CommandError: Bad inputs, a run of another configuration in ``out`` or ``results``, a
            busy ``out``.
    """
    log = log or _to_stderr
    sweep = _resolve(options, log)
    if options.ray and not options.dry_run:
        preflight(options.ray)
    with contextlib.ExitStack() as stack:
        if not options.dry_run:  # decide and run under the lock: no other sweep changes the runs
            sweep.out.mkdir(parents=True, exist_ok=True)
            stack.enter_context(locked(sweep.out))
        decisions = _decide(sweep)
        plan = _log_plan(sweep, decisions, log)
        summary: dict[str, Any] = {"out": str(sweep.out), "plan": plan, "results": {}, "counts": {}}
        if options.dry_run:
            return summary
        manifest = _start_manifest(sweep, options, decisions)
        _execute(sweep, plan, manifest, summary, options, log)
    states = [manifest["runs"][r.name].get("state") for r in sweep.runs]
    summary["counts"] = {s: states.count(s) for s in sorted(set(map(str, states)))}
    return summary


def _execute(
    sweep: _Sweep,
    plan: dict[str, str],
    manifest: dict[str, Any],
    summary: dict[str, Any],
    options: SweepOptions,
    log: Callable[[str], None],
) -> None:
    """Run the planned runs, keeping the manifest current after every result."""
    from tqdm import tqdm

    save = functools.partial(_save, manifest, sweep.out)
    stop = sweep.out / STOP
    stop.unlink(missing_ok=True)
    tasks = _tasks(sweep, plan, stop)
    save()
    planned = sum(1 for r in sweep.runs if plan[r.name] != "left")  # this sitting's share
    bar = tqdm(
        total=planned,
        initial=planned - len(tasks),
        unit="run",
        disable=not options.progress,
        dynamic_ncols=True,
        desc=f"sweep {sweep.study.name}",
    )

    def on_result(result: dict[str, Any]) -> None:
        if result.get("action") == "cancelled":
            return
        _record(manifest, summary, result)
        save()
        bar.update(1)
        if options.progress:
            tqdm.write(_result_line(result), file=sys.stderr)
        else:
            log(_result_line(result))

    try:
        if options.ray:
            run_ray(tasks, options.ray, on_result, num_cpus=options.jobs)
        else:
            run_local(tasks, options.jobs or 1, on_result)
    finally:
        bar.close()
        save()
        stop.unlink(missing_ok=True)


def _save(manifest: dict[str, Any], out: Path) -> None:
    manifest["updated"] = now()
    rundir.write_json(out / MANIFEST, manifest)


def _tasks(sweep: _Sweep, plan: dict[str, str], stop: Path) -> list[dict[str, Any]]:
    """The runs to train or continue, in the sweep's order."""
    done = ("skip", "kept", "left")
    return [
        {
            "name": r.name,
            "run_dir": str(sweep.out / r.name),
            "config": r.config,
            "stop_file": str(stop),
        }
        for r in sweep.ordered()
        if plan[r.name] not in done
    ]


def _record(manifest: dict[str, Any], summary: dict[str, Any], result: dict[str, Any]) -> None:
    """A run's result into its manifest entry and the summary."""
    entry = manifest["runs"][result["name"]]
    entry.update(
        {k: result.get(k) for k in ("state", "action", "timesteps", "wall_s", "error", "host")},
        updated=now(),
    )
    summary["results"][result["name"]] = result


def _result_line(result: dict[str, Any]) -> str:
    """``finished: NAME (new, 64 steps, 3.1 s)``, and the error if any."""
    line = f"{result['state']}: {result['name']} ({result['action']}"
    line += f", {result['timesteps']} steps, {result['wall_s']} s)"
    if result.get("error"):
        line += f": {result['error']}"
    return line
