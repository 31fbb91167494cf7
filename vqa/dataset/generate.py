"""Generating a dataset: episodes of the real environment, recorded frame by frame, with
balanced questions answered by the question engine; in parallel worker processes, each writing
a shard, merged into one file."""

from __future__ import annotations

import contextlib
import logging
import multiprocessing as mp
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from curiosity.errors import InputError
from vqa.dataset.config import GenerateConfig
from vqa.dataset.plan import Plan, episode_rng, make_plan
from vqa.dataset.writer import DatasetWriter, QARow

log = logging.getLogger(__name__)


class GenerationError(RuntimeError):
    """A worker failed or was killed; no output was written."""


def generate_shard(
    config: GenerateConfig,
    path: str | Path,
    shard: tuple[int, int] = (0, 1),
    progress: Callable[[int], None] | None = None,
    provenance: dict[str, Any] | None = None,
) -> int:
    """Generate shard ``shard = (index, count)`` of ``config`` into ``path``.

    Returns:
        Frames written.
    """
    from curiosity import __version__
    from curiosity.env.clevr_env import ClevrRobotEnv
    from curiosity.provenance import git_commit
    from curiosity.provenance import provenance as make_provenance
    from vqa.dataset.questions import FrameQuestionSampler
    from vqa.policies import get_policy
    from vqa.vocab import language_vocabulary, max_question_tokens

    plan = make_plan(config)
    episodes = plan.shard(*shard)
    frames = int(plan.lengths[episodes.start : episodes.stop].sum())
    # The policy first: a trained agent's imports torch, which must not load after a GL context.
    policy = get_policy(config.policy, config.policy_digest)
    env = ClevrRobotEnv(
        obs_type="pixels", resolution=config.resolution, render_quality=config.render_quality
    )
    sampler = FrameQuestionSampler(config.families, plan.heldout)
    writer = DatasetWriter(
        path, config, language_vocabulary(), max_question_tokens(), frames, sorted(plan.heldout)
    )
    try:
        for episode in episodes:
            _record_episode(env, policy, sampler, writer, config, plan, episode)
            if progress is not None:
                progress(int(plan.lengths[episode]))
        writer.finish(
            shard=shard,
            provenance=provenance or make_provenance(),
            git_commit=git_commit(),
            package_version=__version__,
        )
    except BaseException:
        writer.abort()
        raise
    finally:
        env.close()
        close = getattr(policy, "close", None)
        if close is not None:
            close()
    return frames


def _record_episode(
    env: Any,
    policy: Any,
    sampler: Any,
    writer: DatasetWriter,
    config: GenerateConfig,
    plan: Plan,
    episode: int,
) -> None:
    rng = episode_rng(config, episode)
    length = int(plan.lengths[episode])
    obs, info = env.reset(seed=int(rng.integers(2**31 - 1)))
    images = [obs]
    positions = [info["object_positions"]]
    for _ in range(length - 1):
        if getattr(policy, "needs_frame", False):  # a trained agent on pixels
            action = policy(positions[-1], rng, frame=images[-1])
        else:
            action = policy(positions[-1], rng)
        obs, _, _, _, info = env.step(action)
        images.append(obs)
        positions.append(info["object_positions"])
    # Answers are computed on the positions exactly as stored (float32), so the file is
    # self-consistent: re-running the question engine on /positions gives /qa/answer.
    stacked = np.stack(positions).astype(np.float32).astype(np.float64)
    answers = sampler.answers(stacked)
    split = int(plan.splits[episode])
    rows = []
    for t in range(length):
        frame_answers = [a[t] for a in answers]
        chosen = sampler.sample(
            frame_answers,
            config.questions_per_frame,
            rng,
            allow_heldout=split != 0,
            rotation=t,
        )
        frame_rows = []
        for s in chosen:
            nxt = int(answers[s.family_index][t + 1, s.meaning_index]) if t + 1 < length else -1
            frame_rows.append(
                QARow(
                    s.question.text,
                    s.question.program.key,
                    s.family_index,
                    s.question.hops,
                    s.heldout,
                    s.answer,
                    nxt,
                )
            )
        rows.append(frame_rows)
    writer.write_episode(episode, split, np.stack(images), stacked, rows)


def _exit_with_parent(parent: int, interval: float = 0.5) -> None:
    """End this process as soon as its parent (pid ``parent``, as the parent itself gave it) is
    gone: killed parents leave no orphans that go on writing. The pid comes from the parent, not
    from ``os.getppid()`` here: a parent killed while this process was still starting has
    already been replaced by the reaper, whose pid would look like a live parent."""
    import threading

    def watch() -> None:
        while True:
            if os.getppid() != parent:
                os._exit(1)
            time.sleep(interval)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _child_main(
    index: int, kind: str, payload: tuple[Any, ...], counter: Any, errors: Any, parent: int
) -> None:
    """Body of a worker process: generate a shard, or merge shards.

    On failure the message goes to the parent and the process ends with ``os._exit`` at once:
    after an I/O error (a full disk) HDF5's finalisers would otherwise keep writing and can
    crash, and a dead worker's partial file is removed by the parent anyway.
    """
    import sys

    os.environ.setdefault("MUJOCO_GL", "egl")
    sys.unraisablehook = lambda unraisable: None
    _exit_with_parent(parent)
    try:
        if kind == "generate":
            config_json, path, shard, prov = payload

            def progress(n: int) -> None:
                with counter.get_lock():
                    counter.value += n

            generate_shard(GenerateConfig.from_json(config_json), path, shard, progress, prov)
        else:
            from vqa.dataset.merge import merge_files

            parts, path, prov = payload
            merge_files(parts, path, provenance=prov)
    except BaseException as error:  # noqa: BLE001 - reported to the parent
        errors.put((index, f"{type(error).__name__}: {error}"))
        errors.close()
        errors.join_thread()
        os._exit(1)


def generate(
    config: GenerateConfig,
    out: str | Path,
    *,
    workers: int = 1,
    shard: tuple[int, int] | None = None,
    overwrite: bool = False,
    show_progress: bool = True,
    stats: dict[str, float] | None = None,
) -> Path:
    """Generate a dataset (or one shard of it) into ``out``, atomically.

    The work runs in worker processes (also for one worker), each generating a contiguous block
    of episodes into a part file; parts are merged into ``out``. A worker that fails or is
    killed stops the others, and no output is left behind.

    Args:
        config: What to generate.
        out: The final file; written under a temporary name and renamed when complete.
        workers: Worker processes.
        shard: ``(index, count)`` to generate only that shard (for ``ane merge`` later).
        overwrite: Replace an existing ``out``.
        show_progress: Draw a progress bar on stderr.
        stats: If given, filled with timings: ``startup_s`` (until the first episode was
            written), ``generate_s`` (all workers), ``steady_frames_per_s`` (after start-up;
            absent when every frame was written by the first progress poll, too few to tell)
            and ``merge_s``.

    Raises:
        FileExistsError: ``out`` exists and ``overwrite`` is False.
        FileNotFoundError: ``config.policy`` is a run directory that is gone.
        InputError: Bad ``workers``, or a policy not the one of ``config.policy_digest``.
        GenerationError: A worker failed or was killed.
    """
    from curiosity.io import atomic_output
    from curiosity.provenance import provenance

    out = Path(out)
    if workers < 1:
        raise InputError(f"workers must be at least 1, got {workers}")
    if config.policy_digest:  # a trained agent drives: are its weights still the recorded ones?
        from vqa.policies import check_run_policy

        check_run_policy(config.policy, config.policy_digest)
    plan = make_plan(config)
    index, count = shard if shard is not None else (0, 1)
    episodes = plan.shard(index, count)
    total = int(plan.lengths[episodes.start : episodes.stop].sum())
    if shard is None:
        workers = _usable_workers(workers, len(plan.lengths))
    prov = provenance(workers=workers, shard=[index, count])
    with atomic_output(out, overwrite=overwrite) as tmp:
        if shard is not None or workers == 1:
            jobs = [("generate", (config.to_json(), str(tmp), (index, count), prov))]
            _run_children(jobs, total, show_progress, stats)
            return out
        _generate_in_parts(config, tmp, workers, total, prov, show_progress, stats)
    return out


def _usable_workers(workers: int, episodes: int) -> int:
    """No more workers than episodes: none without an episode to make."""
    if workers <= episodes:
        return workers
    log.info("%d workers for %d episodes: using %d", workers, episodes, episodes)
    return max(1, episodes)


def _generate_in_parts(
    config: GenerateConfig,
    tmp: Path,
    workers: int,
    total: int,
    prov: dict[str, Any],
    show_progress: bool,
    stats: dict[str, float] | None,
) -> None:
    """Generate into ``tmp`` with ``workers`` processes, each a contiguous block of episodes
    into a part file, then merge the parts (removed afterwards, also on failure)."""
    parts = [tmp.with_name(f"{tmp.name}.part{i}") for i in range(workers)]
    try:
        jobs = [
            ("generate", (config.to_json(), str(p), (i, workers), prov))
            for i, p in enumerate(parts)
        ]
        _run_children(jobs, total, show_progress, stats)
        start = time.perf_counter()
        _run_children([("merge", ([str(p) for p in parts], str(tmp), prov))], 0, False)
        if stats is not None:
            stats["merge_s"] = time.perf_counter() - start
    finally:
        for part in parts:
            with contextlib.suppress(FileNotFoundError):
                part.unlink()


def _progress_bar(total: int, show: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, unit="frame", disable=not show, dynamic_ncols=True, desc="generating")


def _run_children(
    jobs: list[tuple[str, tuple[Any, ...]]],
    total: int,
    show: bool,
    stats: dict[str, float] | None = None,
) -> None:
    """Run each job in a spawned process; progress from a shared counter; raise on failure."""
    ctx = mp.get_context("spawn")
    counter = ctx.Value("q", 0)
    errors = ctx.Queue()
    parent = os.getpid()
    procs = [
        ctx.Process(
            target=_child_main, args=(i, kind, payload, counter, errors, parent), daemon=True
        )
        for i, (kind, payload) in enumerate(jobs)
    ]
    for proc in procs:
        proc.start()
    bar = _progress_bar(total, show and total > 0)
    first_failure: int | None = None
    start = time.perf_counter()
    first_tick: tuple[float, int] | None = None
    try:
        while any(p.is_alive() for p in procs):
            if first_tick is None and counter.value > 0:
                first_tick = (time.perf_counter(), counter.value)
            bar.n = counter.value
            bar.refresh()
            failed = [i for i, p in enumerate(procs) if p.exitcode not in (None, 0)]
            if failed:
                first_failure = failed[0]
                break  # stop the others (finally) and report this one
            time.sleep(0.2)
        bar.n = counter.value
        bar.refresh()
        end = time.perf_counter()
        if stats is not None and first_tick is not None:
            stats["startup_s"] = first_tick[0] - start
            stats["generate_s"] = end - start
            steady = end - first_tick[0]
            if steady > 0 and counter.value > first_tick[1]:  # frames written after start-up
                stats["steady_frames_per_s"] = (counter.value - first_tick[1]) / steady
    finally:
        for proc in procs:
            if proc.is_alive():
                proc.terminate()
            proc.join()
        bar.close()
    _raise_on_failure(procs, errors, first_failure)


def _raise_on_failure(procs: list[Any], errors: Any, first: int | None) -> None:
    """Raise for the worker that failed first (the others were stopped because of it)."""
    import queue

    messages: dict[int, str] = {}
    while True:
        try:
            index, message = errors.get(timeout=0.2)
        except (queue.Empty, OSError, EOFError):
            break
        messages[index] = message
    if first is None:
        failed = [i for i, p in enumerate(procs) if p.exitcode]
        if not failed and not messages:
            return
        first = min(messages) if messages else failed[0]
    if first in messages:
        raise GenerationError(f"worker {first} failed: {messages[first]}")
    code = procs[first].exitcode
    if code is not None and code < 0:
        raise GenerationError(f"worker {first} was killed (signal {-code})")
    raise GenerationError(f"worker {first} exited with status {code}")
