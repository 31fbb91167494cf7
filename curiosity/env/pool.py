"""Many :class:`~curiosity.env.batch.WorldBatch` shares stepped at once, one on every core.

``N`` worlds are split into ``W + 1`` contiguous shares: this process steps the first itself,
and each of ``W`` worker processes steps one other share (its own physics, random generators,
tasks and one GL context for rendering) and writes the results straight into arrays in shared
memory, so this process reads every world's observation, reward and state without a copy per
world and without pickling arrays. A step costs one small message to each worker and one reply,
and this process, which would otherwise wait, does a share of the work. ``workers=0`` steps
every world here (no start-up, nothing shared). Workers are spawned: a script that makes a pool
needs the ``if __name__ == "__main__":`` guard.

Why processes and not threads: ``mj_step`` releases the GIL (two threads step 1.8x as fast as
one here), but rendering does not (two threads render only 1.2x as fast), while two processes
do both at 2x. Workers ignore SIGINT and SIGTERM, so the parent can still save a checkpoint
after Ctrl-C or a scheduler's stop.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import signal
from dataclasses import fields
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numpy.typing import NDArray

from curiosity.env.batch import StepArrays, WorldBatch, check_actions
from curiosity.errors import CommandError

if TYPE_CHECKING:
    from gymnasium import spaces


class WorkerError(CommandError, RuntimeError):
    """A world worker failed or died (a one-line error of the command that runs the pool)."""


def default_workers(n_envs: int) -> int:
    """Worker processes that use every core: one per core besides this process's, at most one
    per world besides this process's share."""
    from curiosity.provenance import usable_cpus  # here: importing it asks git for the commit

    return max(0, min(int(n_envs), usable_cpus()) - 1)


ArraySpec = tuple[Any, tuple[int, ...], str]
"""How a worker maps one shared array: its raw shared block, shape and dtype string."""


def _allocate(
    ctx: Any,
    n: int,
    observation_space: spaces.Box,
    action_space: spaces.Space,
    resolution: int | None,
    *,
    shared: bool,
) -> tuple[StepArrays, dict[str, ArraySpec]]:
    """The :class:`StepArrays` of ``n`` worlds (frames when ``resolution`` is given) and, when
    ``shared``, in shared memory with the :data:`ArraySpec` of each (else none)."""
    made: list[tuple[NDArray[Any], Any]] = []

    def shared_array(shape: tuple[int, ...], dtype: Any) -> NDArray[Any]:
        dtype = np.dtype(dtype)
        raw = ctx.RawArray("b", max(1, int(np.prod(shape)) * dtype.itemsize))
        array = np.frombuffer(raw, dtype=dtype, count=int(np.prod(shape))).reshape(shape)
        made.append((array, raw))
        return array

    allocator = shared_array if shared else np.zeros
    out = StepArrays.allocate(n, observation_space, action_space, resolution, allocator=allocator)
    specs = {}
    for field in fields(StepArrays):
        array = getattr(out, field.name)
        for candidate, raw in made:
            if candidate is array:
                specs[field.name] = (raw, array.shape, array.dtype.str)
    return out, specs


class WorldPool:
    """``n`` worlds of ``ClevrRobot-v0``: one share stepped in this process, one share in each of
    ``workers`` worker processes, all at the same time.

    Args:
        n: Number of worlds.
        env_kwargs: Constructor arguments of every world's ``ClevrRobotEnv``.
        max_episode_steps: The time limit.
        workers: Worker processes besides this one (0: all worlds here; None:
            :func:`default_workers`).
        frames: Also render frames for state observations.

    Attributes:
        out: The :class:`StepArrays` of all worlds (filled by :meth:`reset` and :meth:`step`).
        shares: ``(start, stop)`` of each share; the first is this process's.
    """

    def __init__(
        self,
        n: int,
        env_kwargs: dict[str, Any],
        max_episode_steps: int,
        *,
        workers: int | None = None,
        frames: bool = False,
    ) -> None:
        from curiosity.env.clevr_env import ClevrRobotEnv

        self.n = int(n)
        if self.n < 1:
            raise ValueError(f"a world pool needs at least one world, got {n}")
        workers = default_workers(self.n) if workers is None else int(workers)
        if not 0 <= workers < self.n:
            raise ValueError(
                f"workers must be between 0 and the number of worlds less one "
                f"({self.n - 1}), got {workers}"
            )
        probe = ClevrRobotEnv(**{**env_kwargs, "frame_in_info": False})  # validates the kwargs
        self.observation_space = probe.observation_space
        self.action_space = probe.action_space
        resolution = probe.resolution if frames else None
        self._workers: list[tuple[Any, Any]] = []
        self._owed: list[int] = []  # replies each worker still has to send
        ctx = mp.get_context("spawn")
        observation_space = cast("spaces.Box", probe.observation_space)  # always a Box
        self.out, specs = _allocate(
            ctx, self.n, observation_space, probe.action_space, resolution, shared=workers > 0
        )
        bounds = np.linspace(0, self.n, workers + 2).round().astype(int)
        self.shares = [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        try:
            for start, stop in self.shares[1:]:
                self._start_worker(ctx, specs, start, stop, env_kwargs, max_episode_steps, frames)
            start, stop = self.shares[0]
            self._batch: WorldBatch | None = WorldBatch(
                stop - start, env_kwargs, max_episode_steps, self.out.rows(start, stop), frames
            )
        except BaseException:
            self.close()
            raise

    def _start_worker(
        self,
        ctx: Any,
        specs: dict[str, ArraySpec],
        start: int,
        stop: int,
        env_kwargs: dict[str, Any],
        max_episode_steps: int,
        frames: bool,
    ) -> None:
        """Start the worker process of worlds ``start:stop`` on the shared arrays ``specs``."""
        parent, child = ctx.Pipe()
        process = ctx.Process(
            target=_serve,
            daemon=True,
            name=f"clevr-worlds-{start}-{stop}",
            args=(child, specs, start, stop, env_kwargs, max_episode_steps, frames),
        )
        process.start()
        child.close()
        self._workers.append((parent, process))
        # Its "built" reply is read by the first command, so the workers' start-up
        # (imports, models) overlaps with whatever this process does meanwhile.
        self._owed.append(1)

    # -- commands ---------------------------------------------------------------------------------

    def reset(self, seeds: list[int | None] | None = None) -> None:
        """New episodes everywhere (``seeds[k]``: reseed world ``k``); fills ``out``."""
        seeds = list(seeds) if seeds is not None else [None] * self.n
        if len(seeds) != self.n:
            raise ValueError(f"{len(seeds)} seeds for {self.n} worlds")
        self._call("reset", [seeds[a:b] for a, b in self.shares])

    def step(self, actions: NDArray[Any]) -> None:
        """Run one action per world; results in ``out``.

        Raises:
            ValueError: If an action is invalid (nothing is stepped).
        """
        self.out.actions[:] = check_actions(self.action_space, actions, self.n)
        self._call("step", None)

    def get_state(self) -> list[dict[str, Any]]:
        """JSON-ready state of every world (see :meth:`WorldBatch.get_state`)."""
        return [s for share in self._call("get_state", None) for s in share]

    def set_state(self, states: list[dict[str, Any]]) -> None:
        """Restore :meth:`get_state`'s output."""
        if len(states) != self.n:
            raise ValueError(f"the saved state has {len(states)} worlds, this pool {self.n}")
        self._call("set_state", [states[a:b] for a, b in self.shares])

    def goals(self) -> list[str]:
        """Each world's current goal text."""
        return [g for share in self._call("goals", None) for g in share]

    def close(self) -> None:
        """Stop the workers and release GL contexts (safe to call twice)."""
        batch = getattr(self, "_batch", None)
        if batch is not None:
            batch.close()
            self._batch = None
        owed = getattr(self, "_owed", [])
        for i, (conn, process) in enumerate(getattr(self, "_workers", [])):
            try:
                # Replies still owed (the "built" message, or a command interrupted by Ctrl-C)
                # come first; then the worker is told to close.
                for _ in range(owed[i]):
                    if conn.poll(10):
                        conn.recv()
                conn.send(("close", None))
                if conn.poll(10):
                    conn.recv()
            except (OSError, EOFError):
                pass
            conn.close()
            process.join(timeout=5)
            if process.is_alive():
                process.terminate()
        self._workers, self._owed = [], []

    def _call(self, command: str, args: list[Any] | None) -> list[Any]:
        """Run ``command`` on every share at once: the workers' first, then this process's."""
        if self._batch is None:
            raise WorkerError("the world pool is closed")
        if any(self._owed):
            self._gather()  # every worker built its worlds
        for i, (conn, process) in enumerate(self._workers, start=1):
            try:
                conn.send((command, None if args is None else args[i]))
            except OSError:  # BrokenPipeError: the worker is gone
                raise _died(process) from None
            self._owed[i - 1] += 1
        try:
            local = _COMMANDS[command](self._batch, None if args is None else args[0])
        finally:
            replies = self._gather()
        return [local, *replies]

    def _gather(self) -> list[Any]:
        replies, errors = [], []
        for i, (conn, process) in enumerate(self._workers):
            try:
                status, value = conn.recv()
                self._owed[i] -= 1
            except (EOFError, OSError):
                raise _died(process) from None
            if status == "error":
                errors.append(value)
            replies.append(value)
        if errors:
            raise WorkerError(errors[0])
        return replies

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass


def _died(process: Any) -> WorkerError:
    """The error for a worker process that is gone (its exit status, or the signal that
    killed it)."""
    process.join(timeout=1)
    code = process.exitcode
    how = (
        f"was killed by {signal.Signals(-code).name}"
        if code is not None and code < 0
        else f"exited with status {code}"
        if code is not None
        else "stopped answering"
    )
    return WorkerError(
        f"world worker {process.name} (pid {process.pid}) {how}; the run "
        "stopped (rerun it, with --resume for a training run)"
    )


_COMMANDS: dict[str, Any] = {
    "step": lambda batch, _: batch.step(),
    "reset": lambda batch, seeds: batch.reset(seeds),
    "get_state": lambda batch, _: batch.get_state(),
    "set_state": lambda batch, states: batch.set_state(states),
    "goals": lambda batch, _: batch.goals(),
}
"""What each command does on one share (in this process or in a worker)."""


def _serve(
    conn: Any,
    specs: dict[str, ArraySpec],
    start: int,
    stop: int,
    env_kwargs: dict[str, Any],
    max_episode_steps: int,
    frames: bool,
) -> None:
    """A worker's loop: build worlds ``start:stop`` on the shared arrays, then serve commands."""
    # Ctrl-C and a scheduler's SIGTERM are the parent's to handle: it stops the workers (and a
    # worker whose parent died gets EOF and exits)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        arrays = {
            name: np.frombuffer(raw, dtype=np.dtype(dtype), count=int(np.prod(shape))).reshape(
                shape
            )
            for name, (raw, shape, dtype) in specs.items()
        }
        given: dict[str, Any] = {f.name: arrays.get(f.name) for f in fields(StepArrays)}
        out = StepArrays(**given)
        out = out.rows(start, stop)
        batch = WorldBatch(stop - start, env_kwargs, max_episode_steps, out, frames)
    except Exception as error:  # noqa: BLE001 - reported to the parent as one line
        conn.send(("error", f"{type(error).__name__}: {error}"))
        return
    conn.send(("ok", None))
    while True:
        try:
            command, arg = conn.recv()
        except (EOFError, OSError):  # the parent is gone
            break
        if command == "close":
            batch.close()
            with contextlib.suppress(OSError):  # the parent may not wait for the reply
                conn.send(("ok", None))
            break
        try:
            reply = ("ok", _COMMANDS[command](batch, arg))
        except Exception as error:  # noqa: BLE001 - reported to the parent as one line
            reply = ("error", f"{type(error).__name__}: {error}")
        try:
            conn.send(reply)
        except OSError:  # the parent is gone
            break
