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
* with ``only`` (``{field: values}``): runs of other values are ``left`` for another sitting.

Runs execute seed by seed (every configuration's seed 0, then seed 1, ...: a sitting cut
short leaves every configuration with the same seeds) in fresh processes (a spawn-context
process pool, one run per process) or as Ray tasks
(:mod:`curiosity.experiments.ray_backend`); both call :func:`execute_run`.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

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
from curiosity.experiments.naming import format_value, group_name, matches, parse_seeds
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
from curiosity.experiments.presets import Study
from curiosity.experiments.ray_backend import preflight, run_ray
from curiosity.training import rundir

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


def _execute(
    runs: list[RunSpec],
    plan: dict[str, str],
    manifest: dict[str, Any],
    summary: dict[str, Any],
    out: Path,
    study: Study,
    *,
    jobs: int | None,
    ray: str | None,
    progress: bool,
    log: Callable[[str], None],
) -> None:
    """Run the planned runs, keeping the manifest current after every result."""
    from tqdm import tqdm

    def save() -> None:
        manifest["updated"] = now()
        rundir.write_json(out / MANIFEST, manifest)

    stop = out / STOP
    stop.unlink(missing_ok=True)
    done = ("skip", "kept", "left")
    order = sorted(runs, key=lambda r: r.seed)  # seed by seed: a cut-off sitting is balanced
    tasks = [
        {"name": r.name, "run_dir": str(out / r.name), "config": r.config, "stop_file": str(stop)}
        for r in order
        if plan[r.name] not in done
    ]
    save()
    planned = sum(1 for r in runs if plan[r.name] != "left")  # this sitting's share
    bar = tqdm(
        total=planned,
        initial=planned - len(tasks),
        unit="run",
        disable=not progress,
        dynamic_ncols=True,
        desc=f"sweep {study.name}",
    )

    def on_result(result: dict[str, Any]) -> None:
        if result.get("action") == "cancelled":
            return
        entry = manifest["runs"][result["name"]]
        entry.update(
            {k: result.get(k) for k in ("state", "action", "timesteps", "wall_s", "error", "host")},
            updated=now(),
        )
        summary["results"][result["name"]] = result
        save()
        bar.update(1)
        line = f"{result['state']}: {result['name']} ({result['action']}"
        line += f", {result['timesteps']} steps, {result['wall_s']} s)"
        if result.get("error"):
            line += f": {result['error']}"
        if progress:
            tqdm.write(line, file=sys.stderr)
        else:
            log(line)

    try:
        if ray:
            run_ray(tasks, ray, on_result, num_cpus=jobs)
        else:
            run_local(tasks, jobs or 1, on_result)
    finally:
        bar.close()
        save()
        stop.unlink(missing_ok=True)


def run_sweep(
    study: Study,
    seeds: list[int],
    out: str | Path,
    *,
    steps: int | None = None,
    obs: str | None = None,
    envs: int | None = None,
    vqa: str | Path | None = None,
    jobs: int | None = None,
    ray: str | None = None,
    dry_run: bool = False,
    progress: bool = True,
    log: Callable[[str], None] | None = None,
    results: str | Path | None = None,
    only: dict[str, set[str]] | None = None,
    borrow: list[str | Path] | None = None,
) -> dict[str, Any]:
    """Plan, check and run a sweep into ``out``.

    Args:
        study: A preset or custom grid (:mod:`curiosity.experiments.presets`).
        seeds: The seeds of every configuration.
        out: The sweep directory.
        steps, obs, envs: Overrides of every run's config.
        vqa: VQA checkpoint of runs with learned answers.
        jobs: Local processes (default 1); with ``ray="local"`` the CPUs of the local Ray.
        ray: None (local processes), ``local`` (start a Ray on this machine), ``auto`` or a
            cluster address (``HOST:6379``, ``ray://HOST:10001``).
        dry_run: Only plan and report what would be done.
        progress: Show a progress bar over runs.
        log: Where one-line messages go (default: stderr).
        results: A results directory whose finished runs are kept, not trained (see above).
        only: Train only the runs with these values (``naming.parse_only``); others are left.
        borrow: Other studies' results directories whose finished runs of a planned
            configuration and seed are kept, not trained (see above).

    Returns:
        ``{"out", "plan": {name: action}, "results": {name: result}, "counts": {state: n}}``.

    Raises:
        CommandError: Bad inputs, a run of another configuration in ``out`` or ``results``, a
            busy ``out``.
    """
    log = log or (lambda text: print(text, file=sys.stderr))
    out = Path(out).expanduser().resolve()
    runs = expand(study, seeds, steps=steps, obs=obs, envs=envs, vqa=vqa)
    results_dir = Path(results).expanduser().resolve() if results is not None else None
    kept = kept_runs(results_dir, runs) if results_dir is not None else {}
    lent = borrowed_runs([Path(b).expanduser().resolve() for b in borrow or []], runs)
    kept.update({n: d for n, d in lent.items() if n not in kept})
    if only:
        unknown = sorted(set(only) - set(runs[0].config))
        if unknown:
            raise CommandError(f"--only {unknown[0]}: not a field of ane train's configuration")
        if not any(matches(r.config, only) for r in runs):
            wanted = " ".join(f"{k}={','.join(sorted(v))}" for k, v in only.items())
            raise CommandError(f"--only {wanted} selects no run of {study.name}")
    previous = previous_manifest(out, study, log, {r.group for r in runs})
    if ray and not dry_run:
        preflight(ray)
    with contextlib.ExitStack() as stack:
        if not dry_run:  # decide and run under the lock: no other sweep changes the runs
            out.mkdir(parents=True, exist_ok=True)
            stack.enter_context(locked(out))
        decisions = {r.name: inspect_run(out / r.name, r.config) for r in runs}
        decisions.update({n: d for n, d in kept.items() if decisions[n].action == "new"})
        if only:
            decisions.update(
                {
                    r.name: Decision("left", "not selected by --only")
                    for r in runs
                    if not matches(r.config, only)
                    and decisions[r.name].action not in ("skip", "kept")
                }
            )
        plan = {name: d.action for name, d in decisions.items()}
        sources = {name: d.source for name, d in decisions.items() if d.source is not None}
        for name, d in decisions.items():
            if d.action in ("resume", "rerun", "extend") and d.reason:
                log(f"{name}: {d.reason}; {d.action}")
        counts = {a: sum(1 for v in plan.values() if v == a) for a in ACTIONS}
        log(
            f"sweep {study.name}: {len(runs)} runs ({len(runs) // len(seeds)} configurations x "
            f"{len(seeds)} seeds) into {out}: "
            + ", ".join(f"{n} {a}" for a, n in counts.items() if n)
        )
        summary: dict[str, Any] = {"out": str(out), "plan": plan, "results": {}, "counts": {}}
        if dry_run:
            return summary
        overrides = {"steps": steps, "obs": obs, "envs": envs, "vqa_checkpoint": runs_vqa(runs)}
        backend = f"ray {ray}" if ray else f"local, {jobs or 1} jobs"
        manifest = new_manifest(
            study,
            seeds,
            runs,
            plan,
            previous,
            out,
            overrides=overrides,
            backend=backend,
            results=results_dir,
            sources=sources,
        )
        _execute(
            runs,
            plan,
            manifest,
            summary,
            out,
            study,
            jobs=jobs,
            ray=ray,
            progress=progress,
            log=log,
        )
    states = [manifest["runs"][r.name].get("state") for r in runs]
    summary["counts"] = {s: states.count(s) for s in sorted(set(map(str, states)))}
    return summary
