"""Benchmarks of the world and the question engine, against their physical floors.

Everything is measured in one process: the floor of a step is the same 40 raw ``mj_step`` calls
(plus, for pixel observations, one ``mujoco.Renderer`` frame at the same resolution without
shadows) on the same model, so the ratios say how much the environment adds.
"""

from __future__ import annotations

import logging
import platform
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from typing import Any, cast

import numpy as np

from curiosity.errors import CommandError
from curiosity.world import NUM_OBJECTS, OBJECT_Z

log = logging.getLogger(__name__)

ORIGINAL = {
    "pixel_step_ms": 37.0,
    "state_step_ms": 1.2,
    "pixel_reset_ms": 240.0,
    "state_reset_ms": 41.0,
    "answer_us_per_question": 4750.0 / 640,
}
"""The original environment's costs on this kind of machine (measured with the original
code; docs/environment.md)."""

TARGETS = {
    "pixel_step_vs_floor": 1.3,
    "state_step_vs_floor": 2.0,
    "state_reset_ms": 1.0,
    "answer_speedup_vs_original": 50.0,
}


@dataclass(frozen=True)
class BenchConfig:
    """What ``ane bench`` measures.

    Attributes:
        steps: Steps timed per measurement.
        resets: Resets timed per measurement.
        answer_repeats: Repeats of each answering measurement.
        batch_scenes: Scenes in the batched answering measurement.
        batch_questions: Questions in the batched answering measurement.
        resolution: Pixel observation size.
        seed: Seed of the env and of the random scenes.
        stream_lines: Lines of the ``ane answer`` stream measurement.
    """

    steps: int = 500
    resets: int = 500
    answer_repeats: int = 200
    batch_scenes: int = 1024
    batch_questions: int = 80
    resolution: int = 64
    seed: int = 0
    stream_lines: int = 20_000


@dataclass(frozen=True, kw_only=True)
class BenchOptions:
    """What ``ane bench`` runs (its flags, :mod:`curiosity.commands.bench`).

    Attributes:
        steps: Steps timed.
        resets: Resets timed.
        quick: A few seconds, rougher figures.
        seed: Seed of env and scenes.
        suite: What to measure: env (the world and question engine), a registered suite such
            as dataset, or all.
        frames: Frames per run of the dataset suite.
        vqa: A VQA checkpoint, for suites that measure learned answers.
        out: Also write the JSON to this file.
    """

    steps: int = 500
    resets: int = 500
    quick: bool = False
    seed: int = 0
    suite: str = "env"
    frames: int | None = None
    vqa: str | None = None
    out: str | None = None


QUICK = BenchConfig(steps=50, resets=50, answer_repeats=20)
"""What ``--quick`` measures (the seed aside)."""


def run_bench(options: BenchOptions) -> dict[str, Any]:
    """The figures of the suites the options name (one suite's alone, several by name).

    Raises:
        CommandError: An unknown suite; a VQA checkpoint that is not there (checked before any
            suite runs).
    """
    from pathlib import Path

    available = suites()
    names = ["env", *available] if options.suite == "all" else [options.suite]
    unknown = [n for n in names if n != "env" and n not in available]
    if unknown:
        raise CommandError(
            f"unknown suite {unknown[0]!r}; available: env, {', '.join(available)}, all"
        )
    if options.vqa and not Path(options.vqa).is_file():
        raise CommandError(f"--vqa {options.vqa}: no such checkpoint")
    if options.quick:
        config = replace(QUICK, seed=options.seed)
    else:
        config = BenchConfig(steps=options.steps, resets=options.resets, seed=options.seed)
    result = {}
    for name in names:
        if name == "env":
            result["env"] = run_benchmarks(config)
        else:
            extra = {"vqa": options.vqa} if options.vqa else {}
            result[name] = available[name](
                quick=options.quick, frames=options.frames, seed=options.seed, **extra
            )
            result[name].setdefault("machine", machine())
    return next(iter(result.values())) if len(result) == 1 else result


def time_per_call(fn: Callable[[], Any], repeats: int) -> float:
    """Median-of-5 mean seconds per call."""
    fn()
    chunk = max(1, repeats // 5)
    means = []
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(chunk):
            fn()
        means.append((time.perf_counter() - start) / chunk)
    return float(np.median(means))


def measure_floors(config: BenchConfig) -> dict[str, float]:
    """Milliseconds of 40 raw ``mj_step`` calls, and of those plus one bare frame."""
    import mujoco

    from curiosity.env.render import load_triton_first, make_camera
    from curiosity.env.scene_xml import SceneOptions, scene_xml

    load_triton_first()  # before this process's first GL context (see curiosity.env.render)
    model = mujoco.MjModel.from_xml_string(scene_xml(SceneOptions()))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)

    def physics() -> None:
        for _ in range(40):
            mujoco.mj_step(model, data)

    renderer = mujoco.Renderer(model, config.resolution, config.resolution)
    camera = make_camera()

    def physics_and_frame() -> None:
        physics()
        renderer.update_scene(data, camera=camera)
        renderer.render()

    state = time_per_call(physics, config.steps) * 1e3
    pixels = time_per_call(physics_and_frame, config.steps) * 1e3
    renderer.close()
    return {"state_floor_ms": state, "pixel_floor_ms": pixels}


def measure_env(config: BenchConfig, obs_type: str) -> dict[str, float]:
    """Milliseconds per step and per reset of ``gymnasium.make('ClevrRobot-v0')``."""
    import gymnasium as gym

    import curiosity  # noqa: F401 - registers the env

    env = gym.make(
        curiosity.ENV_ID, obs_type=obs_type, resolution=config.resolution, disable_env_checker=True
    )
    env.reset(seed=config.seed)
    rng = np.random.default_rng(config.seed)
    n = cast(gym.spaces.Discrete, env.action_space).n  # the default perfect actions
    actions = rng.integers(0, n, size=config.steps * 2)
    counter = iter(range(10**9))

    def step() -> None:
        _, _, terminated, truncated, _ = env.step(int(actions[next(counter) % actions.size]))
        if terminated or truncated:
            env.reset()

    step_ms = time_per_call(step, config.steps) * 1e3
    reset_ms = time_per_call(lambda: env.reset(), config.resets) * 1e3
    env.close()
    return {f"{obs_type}_step_ms": step_ms, f"{obs_type}_reset_ms": reset_ms}


def measure_answering(config: BenchConfig) -> dict[str, float]:
    """Answering cost: all one-hop questions on one scene; a batch of questions x scenes."""
    from curiosity.env.placement import sample_positions
    from curiosity.lang import compile_questions, enumerate_questions

    rng = np.random.default_rng(config.seed)
    one_hop = enumerate_questions("one_hop")
    compiled = compile_questions(one_hop)
    scene = np.concatenate([sample_positions(rng), np.full((NUM_OBJECTS, 1), OBJECT_Z)], axis=1)
    single = time_per_call(lambda: compiled.answer(scene), config.answer_repeats)
    picks = rng.choice(len(one_hop), size=config.batch_questions, replace=False)
    batch_compiled = compile_questions([one_hop[i] for i in picks])
    scenes = np.stack([scene] * config.batch_scenes)
    scenes[:, :, :2] = np.stack([sample_positions(rng) for _ in range(config.batch_scenes)])
    batched = time_per_call(
        lambda: batch_compiled.answer(scenes), max(10, config.answer_repeats // 10)
    )
    pairs = config.batch_scenes * config.batch_questions
    return {
        "one_hop_questions": float(len(one_hop)),
        "answer_one_scene_all_one_hop_us": single * 1e6,
        "answer_one_scene_us_per_question": single * 1e6 / len(one_hop),
        "answer_batch_ms": batched * 1e3,
        "answer_batch_us_per_question_scene": batched * 1e6 / pairs,
    }


def measure_answer_stream(config: BenchConfig) -> dict[str, float]:
    """``ane answer`` on a stream of random scenes and questions (one line in 100 bad): lines
    per second, and the peak memory the stream allocates (traced in a second pass)."""
    import io
    import json
    import os
    import tracemalloc

    from curiosity.answering import answer_stream

    rng = np.random.default_rng(config.seed)
    questions = [
        "There is a blue sphere; are there any red spheres left of it?",
        "There is a red sphere; are there any green balls to the right of it?",
    ]
    lines = []
    for i in range(config.stream_lines):
        positions = rng.uniform(-0.6, 0.6, size=(NUM_OBJECTS, 2)).round(4).tolist()
        record = {"id": i, "positions": positions, "question": questions[i % 2]}
        lines.append("[" * 200 if i % 100 == 99 else json.dumps(record))
    data = ("\n".join(lines) + "\n").encode()
    with open(os.devnull, "w", encoding="utf-8") as sink:
        start = time.perf_counter()
        answer_stream(io.BytesIO(data), sink)
        elapsed = time.perf_counter() - start
        tracemalloc.start()
        answer_stream(io.BytesIO(data), sink)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    return {
        "answer_stream_lines_per_s": config.stream_lines / elapsed,
        "answer_stream_peak_mib": peak / 2**20,
    }


def run_benchmarks(config: BenchConfig = BenchConfig()) -> dict[str, Any]:
    """Run every measurement and return figures, ratios and whether each target is met."""
    import mujoco

    from curiosity import __version__

    figures: dict[str, float] = {}
    for name, fn in (
        ("floors", lambda: measure_floors(config)),
        ("state env", lambda: measure_env(config, "state")),
        ("pixel env", lambda: measure_env(config, "pixels")),
        ("answering", lambda: measure_answering(config)),
        ("answer stream", lambda: measure_answer_stream(config)),
    ):
        log.info("measuring %s", name)
        figures.update(fn())
    per_q = figures["answer_one_scene_us_per_question"]
    per_pair = figures["answer_batch_us_per_question_scene"]
    ratios = {
        "pixel_step_vs_floor": figures["pixels_step_ms"] / figures["pixel_floor_ms"],
        "state_step_vs_floor": figures["state_step_ms"] / figures["state_floor_ms"],
        "pixel_step_speedup_vs_original": ORIGINAL["pixel_step_ms"] / figures["pixels_step_ms"],
        "state_step_speedup_vs_original": ORIGINAL["state_step_ms"] / figures["state_step_ms"],
        "pixel_reset_speedup_vs_original": ORIGINAL["pixel_reset_ms"] / figures["pixels_reset_ms"],
        "state_reset_speedup_vs_original": ORIGINAL["state_reset_ms"] / figures["state_reset_ms"],
        "answer_one_scene_speedup_vs_original": ORIGINAL["answer_us_per_question"] / per_q,
        "answer_batch_speedup_vs_original": ORIGINAL["answer_us_per_question"] / per_pair,
    }
    met = {
        "pixel_step_within_1.3x_floor": ratios["pixel_step_vs_floor"]
        <= TARGETS["pixel_step_vs_floor"],
        "state_step_within_2x_floor": ratios["state_step_vs_floor"]
        <= TARGETS["state_step_vs_floor"],
        "state_reset_within_1ms": figures["state_reset_ms"] <= TARGETS["state_reset_ms"],
        "answer_one_scene_50x": ratios["answer_one_scene_speedup_vs_original"]
        >= TARGETS["answer_speedup_vs_original"],
        "answer_batch_50x": ratios["answer_batch_speedup_vs_original"]
        >= TARGETS["answer_speedup_vs_original"],
    }
    return {
        "figures": {k: round(v, 4) for k, v in figures.items()},
        "ratios": {k: round(v, 3) for k, v in ratios.items()},
        "targets_met": met,
        "original": ORIGINAL,
        "config": asdict(config),
        "versions": {
            "ask_and_explore": __version__,
            "mujoco": mujoco.__version__,
            "numpy": np.__version__,
            "python": platform.python_version(),
        },
        "machine": machine(),
    }


def machine() -> dict[str, Any]:
    """The processor the figures were measured on (``provenance.cpu``: model, id, widest vector
    instructions, cores) and the CPUs this process may use, so that benchmarks of two sessions
    can be told apart by processor (this machine's speed varies 2-3x between sessions)."""
    from curiosity.provenance import cpu, usable_cpus

    return {**cpu(), "cpus": usable_cpus()}


def suites() -> dict[str, Callable[..., dict[str, Any]]]:
    """Benchmark suites registered by other packages (entry-point group ``ane.benchmarks``),
    each a function ``run(quick, frames, seed) -> dict``."""
    from importlib.metadata import entry_points

    found: dict[str, Callable[..., dict[str, Any]]] = {}
    for ep in entry_points(group="ane.benchmarks"):
        found[ep.name] = ep.load()
    return found
