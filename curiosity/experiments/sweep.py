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
  as threads) is refused: the sweep stops before anything runs.

Runs execute in fresh processes (a spawn-context process pool, one run per process) or as Ray
tasks (:mod:`curiosity.experiments.ray_backend`); both call :func:`execute_run`.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import re
import sys
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from curiosity.errors import CommandError
from curiosity.experiments.presets import SWEEP_BASE, Study, merged_grid
from curiosity.training import rundir

MANIFEST = "sweep.json"
KIND = "ane-sweep"
LOCK = ".sweep.lock"
STOP = ".sweep.stop"
"""Made by an interrupted sweep: a run that a worker picks up after it is not started."""
OPERATIONAL = ("threads", "device", "vec_env", "workers", "checkpoint_every")
"""Config fields that do not change what a run learns: ignored when matching a stored run."""

ACTIONS = ("new", "skip", "extend", "resume", "rerun")
TRACEBACK = "traceback.txt"
"""Written into a run directory whose run raised (the manifest keeps the one-line error)."""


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
    """What a sweep does with a run: one of ``ACTIONS``, and why."""

    action: str
    reason: str = ""


class ConfigMismatch(CommandError):
    """A run directory holds a run of another configuration."""


# -- naming ---------------------------------------------------------------------------------------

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
        raise CommandError(f"--seeds must be a count (3), a list (0,1,2) or a range (0-4), "
                           f"got {text!r}") from None  # fmt: skip
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise CommandError(f"--seeds {text!r}: need at least one seed, none negative or repeated")
    return seeds


# -- planning -------------------------------------------------------------------------------------


def expand(study: Study, seeds: list[int], *, steps: int | None = None, obs: str | None = None,
           envs: int | None = None, vqa: str | Path | None = None) -> list[RunSpec]:  # fmt: skip
    """The study's runs: every grid combination x every seed.

    A run's config is, by priority: seed, grid values, the overrides given here, the study's
    base, :data:`SWEEP_BASE`, the TrainConfig defaults. ``vqa`` is the checkpoint of runs with
    learned answers; runs with ``answers="oracle"`` carry none.

    Raises:
        CommandError: A missing checkpoint, an override of a grid field, an invalid config.
    """
    from curiosity.training.config import TrainConfig

    overrides = {k: v for k, v in (("steps", steps), ("obs", obs), ("envs", envs)) if v is not None}
    clash = sorted(set(overrides) & set(study.fields))
    if clash:
        raise CommandError(f"--{clash[0]} sets {clash[0]}, which the grid of {study.name} varies")
    if vqa is not None:
        vqa = Path(vqa).expanduser().resolve()
        if not vqa.is_file():
            raise CommandError(f"no VQA checkpoint at {vqa}")
    elif study.needs_vqa:
        raise CommandError(f"the {study.name} study needs --vqa CHECKPOINT (a learned answerer "
                           "trained by ane train-vqa)")  # fmt: skip
    combos = [dict(zip(grid, values, strict=True)) for grid in study.grids
              for values in itertools.product(*grid.values())]  # fmt: skip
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


def _comparable(config: dict[str, Any]) -> dict[str, Any]:
    """The resolved config as stored in config.json, less steps and operational fields."""
    from curiosity.training.config import TrainConfig
    from curiosity.training.run import json_config

    resolved = json_config(TrainConfig.from_dict(config).resolved())
    return {k: v for k, v in resolved.items() if k not in OPERATIONAL and k != "steps"}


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
        have = _comparable(stored)
    except (TypeError, ValueError) as error:
        raise ConfigMismatch(f"{run_dir} holds a run this version cannot read ({error}); use "
                             "another --out or remove it") from None  # fmt: skip
    want = _comparable(config)
    diff = sorted(k for k in set(have) | set(want) if have.get(k) != want.get(k))
    stored_steps = int(stored.get("steps", 0))
    if diff or stored_steps > config["steps"]:
        what = ", ".join(f"{k} {have.get(k)!r} -> {want.get(k)!r}" for k in diff[:3]) or (
            f"steps {stored_steps} -> {config['steps']}")  # fmt: skip
        raise ConfigMismatch(f"{run_dir} was trained with another configuration ({what}); use "
                             "another --out or remove that run directory")  # fmt: skip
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


# -- execution ------------------------------------------------------------------------------------


def execute_run(task: dict[str, Any]) -> dict[str, Any]:
    """Train one run of a sweep (the worker function of both backends).

    Decides from the run directory again (so a retried task does the right thing), trains and
    returns a result; never raises for a failed run.

    Args:
        task: ``{"name", "run_dir", "config"}`` and optionally ``stop_file``: when that file
            exists the run is not started (its result says ``cancelled``).

    Returns:
        ``{"name", "action", "state", "timesteps", "wall_s", "error", "host"}``.
    """
    import socket

    start = time.perf_counter()
    run_dir = Path(task["run_dir"])
    result: dict[str, Any] = {
        "name": task["name"],
        "action": None,
        "state": "failed",
        "timesteps": 0,
        "error": None,
        "host": socket.gethostname(),
    }
    stop = task.get("stop_file")
    if stop and Path(stop).exists():
        result.update(state="pending", action="cancelled", wall_s=0.0)
        return result
    try:
        decision = inspect_run(run_dir, task["config"])
        result["action"] = decision.action
        if decision.action == "skip":
            status = rundir.read_json(run_dir / rundir.STATUS)
        else:
            from curiosity.training.config import TrainConfig
            from curiosity.training.run import train

            status = train(TrainConfig.from_dict(task["config"]), run_dir,
                           resume=decision.action in ("resume", "extend"),
                           force=decision.action in ("new", "rerun"), progress=False)  # fmt: skip
        result.update(state=status["state"], timesteps=int(status.get("timesteps", 0)))
    except KeyboardInterrupt:
        result.update(state="interrupted", error="interrupted")
        with contextlib.suppress(FileNotFoundError, ValueError, AttributeError):
            result["timesteps"] = int(rundir.read_json(run_dir / rundir.STATUS)["timesteps"])
    except Exception as error:  # noqa: BLE001 - a failed run is a result, not a crashed sweep
        result["error"] = " ".join(f"{type(error).__name__}: {error}".split())
        with contextlib.suppress(OSError):
            if run_dir.is_dir():
                (run_dir / TRACEBACK).write_text(traceback.format_exc())
    result["wall_s"] = round(time.perf_counter() - start, 2)
    return result


def failed_result(task: dict[str, Any], error: BaseException | str) -> dict[str, Any]:
    """The result of a task whose worker died (no result came back)."""
    text = error if isinstance(error, str) else f"{type(error).__name__}: {error}"
    return {"name": task["name"], "action": None, "state": "failed", "timesteps": 0,
            "error": " ".join(text.split())[:500], "host": None, "wall_s": None}  # fmt: skip


OnResult = Callable[[dict[str, Any]], None]


PRELOAD = [
    "curiosity.training.run",
    "curiosity.training.envs",
    "stable_baselines3",
    "mujoco",
    "torch._dynamo",
]
"""Modules the fork server imports once, so each fresh worker starts without importing torch."""


def _context() -> Any:
    """Fresh worker processes: forked from a clean fork server that has imported the training
    code (no CUDA, no threads yet), or spawned where there is no fork server."""
    import multiprocessing

    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(PRELOAD)
        return context
    return multiprocessing.get_context("spawn")


def run_local(tasks: list[dict[str, Any]], jobs: int, on_result: OnResult) -> None:
    """Run the tasks in a pool of ``jobs`` fresh processes (one run per process).

    On Ctrl-C the running workers save and stop (they get the SIGINT too), queued runs are
    cancelled (the tasks' ``stop_file`` is made for those already handed to the pool) and the
    results that came back are still reported before ``KeyboardInterrupt`` goes on.
    """
    from concurrent.futures import ProcessPoolExecutor, as_completed

    if not tasks:
        return
    # one run per worker process (Python 3.10 has no max_tasks_per_child: workers are reused)
    extra = {"max_tasks_per_child": 1} if sys.version_info >= (3, 11) else {}
    pool = ProcessPoolExecutor(max_workers=max(1, min(jobs, len(tasks))),
                               mp_context=_context(), **extra)  # fmt: skip
    futures = {pool.submit(execute_run, task): task for task in tasks}
    reported: set[Any] = set()

    def report(future: Any) -> None:
        reported.add(future)
        try:
            result = future.result()
        except Exception as error:  # noqa: BLE001 - e.g. BrokenProcessPool: a worker died
            result = failed_result(futures[future], error)
        on_result(result)

    try:
        for future in as_completed(futures):
            report(future)
    except KeyboardInterrupt:
        for stop in {t["stop_file"] for t in tasks if t.get("stop_file")}:
            with contextlib.suppress(OSError):
                Path(stop).touch()
        pool.shutdown(wait=True, cancel_futures=True)  # workers got the SIGINT too
        for future in futures:
            if future.done() and not future.cancelled() and future not in reported:
                report(future)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


# -- the manifest ---------------------------------------------------------------------------------


def _now() -> str:
    import datetime as dt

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
def _locked(out: Path) -> Iterator[None]:
    """Hold the sweep directory's lock (one sweep at a time per directory)."""
    import fcntl

    with (out / LOCK).open("w") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise CommandError(f"another sweep is running in {out}") from None
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _previous_manifest(out: Path, study: Study, log: Callable[[str], None]) -> dict[str, Any]:
    if not out.exists():
        return {}
    if not out.is_dir():
        raise CommandError(f"--out {out} is not a directory")
    if not (out / MANIFEST).exists():
        if any(p.name not in (LOCK, STOP) for p in out.iterdir()):
            raise CommandError(f"{out} exists and is not a sweep directory (no {MANIFEST}); use "
                               "a new or empty --out")  # fmt: skip
        return {}
    try:
        previous = read_manifest(out)
    except CommandError as error:
        log(f"warning: {error}; writing a new manifest (runs are checked one by one)")
        return {}
    if previous.get("preset") != study.name:
        raise CommandError(f"{out} holds the sweep {previous.get('preset')!r}, not "
                           f"{study.name!r}; use another --out")  # fmt: skip
    return previous


# -- the sweep ------------------------------------------------------------------------------------


def runs_vqa(runs: list[RunSpec]) -> str | None:
    """The VQA checkpoint the runs use (None: oracle answers only)."""
    return next((r.config["vqa_checkpoint"] for r in runs if r.config.get("vqa_checkpoint")),
                None)  # fmt: skip


def _new_manifest(study: Study, seeds: list[int], runs: list[RunSpec], plan: dict[str, str],
                  previous: dict[str, Any], out: Path, *, overrides: dict[str, Any],
                  backend: str) -> dict[str, Any]:  # fmt: skip
    manifest = {
        "kind": KIND, "version": 1, "preset": study.name, "study": study.to_json(),
        "fields": list(merged_grid(study.grid)),  # the grid's field order (keys get sorted)
        "seeds": seeds, "steps": runs[0].config["steps"], "overrides": overrides,
        "backend": backend, "created": previous.get("created", _now()), "updated": _now(),
        "runs": dict(previous.get("runs", {})),
    }  # fmt: skip
    for r in runs:
        entry = manifest["runs"].get(r.name, {})
        entry.update(group=r.group, seed=r.seed, params=r.params, action=plan[r.name],
                     state="pending", error=None)  # fmt: skip
        if plan[r.name] == "skip":
            status = rundir.read_json(out / r.name / rundir.STATUS)
            entry.update(state="finished", timesteps=status.get("timesteps"),
                         wall_s=status.get("wall_s"))  # fmt: skip
        manifest["runs"][r.name] = entry
    return manifest


def _execute(runs: list[RunSpec], plan: dict[str, str], manifest: dict[str, Any],
             summary: dict[str, Any], out: Path, study: Study, *, jobs: int | None,
             ray: str | None, progress: bool, log: Callable[[str], None]) -> None:  # fmt: skip
    """Run the planned runs, keeping the manifest current after every result."""
    from tqdm import tqdm

    def save() -> None:
        manifest["updated"] = _now()
        rundir.write_json(out / MANIFEST, manifest)

    stop = out / STOP
    stop.unlink(missing_ok=True)
    tasks = [{"name": r.name, "run_dir": str(out / r.name), "config": r.config,
              "stop_file": str(stop)} for r in runs if plan[r.name] != "skip"]  # fmt: skip
    save()
    bar = tqdm(
        total=len(runs),
        initial=len(runs) - len(tasks),
        unit="run",
        disable=not progress,
        dynamic_ncols=True,
        desc=f"sweep {study.name}",
    )

    def on_result(result: dict[str, Any]) -> None:
        if result.get("action") == "cancelled":
            return
        entry = manifest["runs"][result["name"]]
        entry.update({k: result.get(k) for k in ("state", "action", "timesteps", "wall_s",
                                                 "error", "host")}, updated=_now())  # fmt: skip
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
            from curiosity.experiments.ray_backend import run_ray

            run_ray(tasks, ray, on_result, num_cpus=jobs)
        else:
            run_local(tasks, jobs or 1, on_result)
    finally:
        bar.close()
        save()
        stop.unlink(missing_ok=True)


def run_sweep(study: Study, seeds: list[int], out: str | Path, *, steps: int | None = None,
              obs: str | None = None, envs: int | None = None, vqa: str | Path | None = None,
              jobs: int | None = None, ray: str | None = None, dry_run: bool = False,
              progress: bool = True, log: Callable[[str], None] | None = None,
              ) -> dict[str, Any]:  # fmt: skip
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

    Returns:
        ``{"out", "plan": {name: action}, "results": {name: result}, "counts": {state: n}}``.

    Raises:
        CommandError: Bad inputs, a run of another configuration in ``out``, a busy ``out``.
    """
    log = log or (lambda text: print(text, file=sys.stderr))
    out = Path(out).expanduser().resolve()
    runs = expand(study, seeds, steps=steps, obs=obs, envs=envs, vqa=vqa)
    previous = _previous_manifest(out, study, log)
    if ray and not dry_run:
        from curiosity.experiments.ray_backend import preflight

        preflight(ray)
    with contextlib.ExitStack() as stack:
        if not dry_run:  # decide and run under the lock: no other sweep changes the runs
            out.mkdir(parents=True, exist_ok=True)
            stack.enter_context(_locked(out))
        decisions = {r.name: inspect_run(out / r.name, r.config) for r in runs}
        plan = {name: d.action for name, d in decisions.items()}
        for name, d in decisions.items():
            if d.action in ("resume", "rerun", "extend") and d.reason:
                log(f"{name}: {d.reason}; {d.action}")
        counts = {a: sum(1 for v in plan.values() if v == a) for a in ACTIONS}
        log(f"sweep {study.name}: {len(runs)} runs ({len(runs) // len(seeds)} configurations x "
            f"{len(seeds)} seeds) into {out}: "
            + ", ".join(f"{n} {a}" for a, n in counts.items() if n))  # fmt: skip
        summary: dict[str, Any] = {"out": str(out), "plan": plan, "results": {}, "counts": {}}
        if dry_run:
            return summary
        overrides = {"steps": steps, "obs": obs, "envs": envs, "vqa_checkpoint": runs_vqa(runs)}
        backend = f"ray {ray}" if ray else f"local, {jobs or 1} jobs"
        manifest = _new_manifest(
            study, seeds, runs, plan, previous, out, overrides=overrides, backend=backend
        )
        _execute(runs, plan, manifest, summary, out, study, jobs=jobs, ray=ray,
                 progress=progress, log=log)  # fmt: skip
    states = [manifest["runs"][r.name].get("state") for r in runs]
    summary["counts"] = {s: states.count(s) for s in sorted(set(map(str, states)))}
    return summary
