"""The runs of a sweep as Ray tasks: one remote task per run, calling the same
:func:`~curiosity.experiments.sweep.execute_run` as the local process pool.

Ray does the scheduling (each task asks for the CPUs of its run's torch threads, and a GPU for
``device="cuda"``); the driver only submits the tasks and gathers their results as they finish.
Each task runs in a fresh worker process (``max_calls=1``). The run directories are written by
the workers, so on a cluster the sweep directory must be on a file system every node sees, and
the project must be installed on every node (the same Python, Ray and working tree).
"""

from __future__ import annotations

import os
import signal
import threading
from typing import Any

from curiosity.errors import CommandError
from curiosity.experiments.local import OnResult, execute_run, failed_result

FORWARDED_ENV = ("MUJOCO_GL", "PYOPENGL_PLATFORM")
"""Environment variables of the driver that the workers get too (rendering back end)."""


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise CommandError(
            "--ray needs Ray, which is not installed: pip install "
            "'ask-and-explore[ray]' (or 'ray>=2.9')"
        ) from None
    return ray


PROBE_TIMEOUT_S = 10.0


def _probe(address: str) -> None:
    """Fail fast when nothing listens at a ``HOST:PORT`` address (Ray itself retries for
    minutes). ``auto`` and ``local`` are left to Ray."""
    import socket

    if address in ("auto", "local"):
        return
    target = address.split("://", 1)[-1]
    host, _, port = target.rpartition(":")
    if not host or not port.isdigit():
        raise CommandError(f"--ray {address!r}: expected auto, local, HOST:PORT or ray://HOST:PORT")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=PROBE_TIMEOUT_S).close()
    except OSError as error:
        raise CommandError(
            f"cannot reach the Ray cluster at {address}: {error} (is `ray start "
            "--head` running there?)"
        ) from None


def preflight(address: str) -> None:
    """Check, before a sweep starts, that Ray is installed and the address can be reached.

    Raises:
        CommandError: Ray is missing, the address is malformed or nothing listens there.
    """
    _import_ray()
    _probe(address)


def _init(ray: Any, address: str, num_cpus: int | None) -> None:
    """Connect to (or start) Ray. ``ray.init`` installs a SIGTERM handler of its own (an exit),
    which would replace the sweep's (:func:`curiosity.stopping.interrupts`: a stop like Ctrl-C)
    for the rest of the process; the handler in place before is put back."""
    _probe(address)
    env = {k: os.environ[k] for k in FORWARDED_ENV if k in os.environ}
    kwargs: dict[str, Any] = {"log_to_driver": False}
    if env:
        kwargs["runtime_env"] = {"env_vars": env}
    sigterm = signal.getsignal(signal.SIGTERM)
    try:
        if address == "local":
            ray.init(num_cpus=num_cpus, include_dashboard=False, **kwargs)
        else:
            ray.init(address=address, **kwargs)
    except (ConnectionError, RuntimeError, ValueError) as error:
        raise CommandError(
            f"cannot connect to the Ray cluster at {address!r}: "
            f"{' '.join(str(error).split())[:300]}"
        ) from None
    finally:
        if sigterm is not None and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, sigterm)


def _resources(config: dict[str, Any]) -> dict[str, Any]:
    options: dict[str, Any] = {"num_cpus": max(1, int(config.get("threads") or 1))}
    if str(config.get("device", "cpu")).startswith("cuda"):
        options["num_gpus"] = 1
    return options


def run_ray(
    tasks: list[dict[str, Any]], address: str, on_result: OnResult, *, num_cpus: int | None = None
) -> None:
    """Run the tasks on Ray and pass each result to ``on_result`` as it arrives.

    Args:
        tasks: ``{"name", "run_dir", "config"}`` each (see ``execute_run``).
        address: ``local`` (start a Ray instance here with ``num_cpus`` CPUs, all by default),
            ``auto`` (the cluster this node belongs to) or a cluster address (``HOST:6379``,
            ``ray://HOST:10001``). If Ray is already initialised in this process, that instance
            is used and left running.
        on_result: Called with every run's result in the driver.
        num_cpus: CPUs of a ``local`` Ray.

    Raises:
        CommandError: Ray is missing or the cluster cannot be reached.
    """
    ray = _import_ray()
    if not tasks:
        return
    started = not ray.is_initialized()
    if started:
        _init(ray, address, num_cpus)
    try:
        # A worker process exits after its run (fresh process per run, like the local pool);
        # a worker that dies (node lost) is retried: execute_run decides again from the run dir.
        remote = ray.remote(max_calls=1, max_retries=2)(execute_run)
        pending: dict[Any, dict[str, Any]] = {}
        for task in tasks:
            ref = remote.options(
                name=f"ane-run {task['name']}", **_resources(task["config"])
            ).remote(task)
            pending[ref] = task
        try:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    task = pending.pop(ref)
                    try:
                        result = ray.get(ref)
                    except Exception as error:  # noqa: BLE001 - RayTaskError, WorkerCrashedError
                        result = failed_result(task, error)
                    on_result(result)
        except KeyboardInterrupt:
            for ref in pending:
                ray.cancel(ref)
            raise
    finally:
        if started:
            ray.shutdown()
