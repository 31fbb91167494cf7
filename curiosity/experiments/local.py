"""Running a sweep's runs in fresh local processes (and the worker function that Ray calls
too): one run per process; SIGINT or SIGTERM saves the running ones and cancels the queued
ones."""

from __future__ import annotations

import contextlib
import logging
import signal
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from curiosity.experiments.plan import inspect_run
from curiosity.stopping import signal_of
from curiosity.training import rundir

log = logging.getLogger(__name__)

TRACEBACK = "traceback.txt"
"""Written into a run directory whose run raised (the manifest keeps the one-line error)."""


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

            status = train(
                TrainConfig.from_dict(task["config"]),
                run_dir,
                resume=decision.action in ("resume", "extend"),
                force=decision.action in ("new", "rerun"),
                progress=False,
            )
        result.update(state=status["state"], timesteps=int(status.get("timesteps", 0)))
    except KeyboardInterrupt:
        result.update(state="interrupted", error="interrupted")
        with contextlib.suppress(FileNotFoundError, ValueError, AttributeError, KeyError):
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
    return {
        "name": task["name"],
        "action": None,
        "state": "failed",
        "timesteps": 0,
        "error": " ".join(text.split())[:500],
        "host": None,
        "wall_s": None,
    }


OnResult = Callable[[dict[str, Any]], None]


PRELOAD = [
    "curiosity.experiments.forkserver_init",  # first: the server ignores SIGTERM
    "curiosity.provenance",  # first: the commit of the code the server loads (LOADED_COMMIT)
    "curiosity.training.run",
    "curiosity.training.envs",
    "stable_baselines3",
    "mujoco",
    "torch._dynamo",
]
"""Modules the fork server imports once, so each fresh worker starts without importing torch.
Workers run the code as the server loaded it when the sweep started: a checkout changed under a
running sweep reaches its runs only in part (modules imported later come from the disk), so
stop the sweep before changing the code it runs."""


def _context() -> Any:
    """Fresh worker processes: forked from a clean fork server that has imported the training
    code (no CUDA, no threads yet), or spawned where there is no fork server."""
    import multiprocessing

    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(PRELOAD)
        return context
    return multiprocessing.get_context("spawn")


def worker_init() -> None:
    """Each worker process of a local sweep stops on SIGTERM again (its fork server ignores
    it: :mod:`curiosity.experiments.forkserver_init`)."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def run_local(tasks: list[dict[str, Any]], jobs: int, on_result: OnResult) -> None:
    """Run the tasks in a pool of ``jobs`` fresh processes (one run per process).

    On SIGINT or SIGTERM (to the sweep's PID or its process group) the signal is forwarded to
    every running worker, whose run saves a checkpoint and stops; queued runs are cancelled (the
    tasks' ``stop_file`` is made for those already handed to the pool); workers still running
    after the runs' grace (:func:`curiosity.stopping.grace_s`) plus a margin are killed with
    their children, and the results that came back are still reported before the
    ``KeyboardInterrupt`` goes on.
    """
    from concurrent.futures import ProcessPoolExecutor, as_completed

    if not tasks:
        return
    # one run per worker process (Python 3.10 has no max_tasks_per_child: workers are reused)
    extra: dict[str, Any] = {"max_tasks_per_child": 1} if sys.version_info >= (3, 11) else {}
    pool = ProcessPoolExecutor(
        max_workers=max(1, min(jobs, len(tasks))),
        mp_context=_context(),
        initializer=worker_init,
        **extra,
    )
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
    except KeyboardInterrupt as error:
        for stop in {t["stop_file"] for t in tasks if t.get("stop_file")}:
            with contextlib.suppress(OSError):
                Path(stop).touch()
        for future in futures:
            future.cancel()  # the queued ones
        running = [f for f in futures if not f.done() and f not in reported]
        _stop_runs(pool, signal_of(error), running, report)
        for future in futures:
            if future.done() and not future.cancelled() and future not in reported:
                report(future)
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _stop_runs(pool: Any, signum: int, running: list[Any], report: Callable[[Any], None]) -> None:
    """Stop the runs of a sweep that got ``signum``: the signal goes on to every worker (a
    signal to the sweep's PID alone reaches no run; one to its process group reaches each twice,
    which a run takes as one), their results are reported as they come, and workers still
    running after the runs' grace are killed with everything they started."""
    from concurrent.futures import TimeoutError as FutureTimeout
    from concurrent.futures import as_completed

    from curiosity.stopping import SWEEP_MARGIN_S, grace_s, interrupts_forwarded, kill_all, send

    workers = list(getattr(pool, "_processes", None) or {})
    send(workers, signum)
    wait = grace_s() + SWEEP_MARGIN_S
    log.warning(
        "%s: stopping %d running run(s); each saves a checkpoint (at most %.0f s)",
        signal.Signals(signum).name,
        len(running),
        wait,
    )
    try:
        with interrupts_forwarded(workers):  # another signal: the runs stop at once
            for future in as_completed(running, timeout=wait):
                report(future)
    except FutureTimeout:
        log.warning("runs still running %.0f s after the stop: killing them", wait)
        kill_all(workers)
