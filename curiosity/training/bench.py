"""Benchmark of full training (``ane bench --suite training``): environment steps per second of
PPO with each method, state and pixel observations, on SB3's reference vec env and on the
batched one, beside the machine's physics floors, all measured in one run.

* Floors: 40 raw ``mj_step`` calls (state) and those plus one bare 64x64 frame (pixels), timed
  in one process (:func:`curiosity.bench.measure_floors`); the N-core floor is N times that rate.
  This machine's speed drifts by up to 2x within minutes, so the floors are measured again just
  before and just after every configuration and each ratio uses its own configuration's floors.
* Each configuration trains for a few rollouts in a temporary directory; the figure is the
  steady rate (the first rollout, which includes start-up, is dropped): collection and the PPO
  and curiosity updates together, as ``steps_per_s`` in ``metrics.csv``.
* ``reference``: ``--vec-env dummy`` (SB3's ``DummyVecEnv`` of ``Monitor(TimeLimit(env))``);
  ``batched``: the default ``ClevrVecEnv`` (workers on every core).
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from curiosity.training import rundir
from curiosity.training.config import METHODS, Method, TrainConfig
from curiosity.training.run import train


def _rate(config: TrainConfig, folder: Path) -> tuple[float, float]:
    """(steady steps/s, seconds of set-up before the first environment step)."""
    status = train(config, folder, force=True, progress=False)
    rows = rundir.read_metrics(folder / rundir.METRICS)
    return float(np.median([r["steps_per_s"] for r in rows[1:]])), float(status["startup_s"])


def floors(seed: int) -> dict[str, float]:
    """The floors on the usable cores, now: steps/s of bare ``mj_step`` physics for state
    observations and with a frame rendered per step for pixels."""
    from curiosity.bench import BenchConfig, measure_floors
    from curiosity.provenance import usable_cpus

    cores = usable_cpus()
    ms = measure_floors(BenchConfig(steps=100, seed=seed))
    return {
        "state": cores * 1e3 / ms["state_floor_ms"],
        "pixels": cores * 1e3 / ms["pixel_floor_ms"],
    }


PHASES: tuple[str, ...] = (
    "physics_floor",
    "env_overhead",
    "inference",
    "answers",
    "intrinsic_reward",
    "gae",
    "critic_update",
    "module_update",
    "ppo_update",
)
"""The parts of a rollout in the breakdown (milliseconds per rollout):

* ``physics_floor``: the rollout's ``mj_step`` calls at the cores' floor rate (measured beside
  it), the least the env can cost;
* ``env_overhead``: the rest of the time the training process waits for the worlds' step
  (placement, observations, the pool's hand-over, and the share of worlds it steps itself);
* ``inference``: the rest of the collection: the policy's forward pass per step, SB3's rollout
  buffer, the per-step callbacks;
* ``answers``: asking the questions about the states before and after every step (Ask & Explore);
* ``intrinsic_reward``: the curiosity module's rewards and the normalisation, at the rollout's end;
* ``gae``: returns and advantages computed again (with V_int's values for two-stream returns);
* ``critic_update``: V_int's training (two-stream returns);
* ``module_update``: ICM's or RND's training;
* ``ppo_update``: PPO's update (``LeanPPO.train``).
"""


def _phase_ms(config: TrainConfig, folder: Path) -> dict[str, float]:
    """Milliseconds per rollout in each stopwatch of :mod:`curiosity.timing` for one run."""
    from curiosity import timing

    timing.start()
    try:
        train(config, folder, force=True, progress=False)
    finally:
        seconds = timing.stop()
    rollouts = config.steps // (config.n_steps * config.envs)
    return {k: v * 1e3 / rollouts for k, v in seconds.items()}


def split_rollout(ms: dict[str, float], steps: int, floor: float) -> dict[str, float]:
    """The :data:`PHASES` (and ``total``) of a rollout of ``steps`` environment steps from the
    stopwatches' milliseconds ``ms``, with the physics floor ``floor`` (steps/s of the cores).

    The collection's stopwatch holds the env's steps, the answers and the callbacks at the
    rollout's end; what is left of it is the policy's inference and SB3's bookkeeping.
    """
    physics = steps / floor * 1e3
    env = ms.get("env", 0.0)
    ends = sum(
        ms.get(k, 0.0) for k in ("intrinsic_reward", "gae", "critic_update", "module_update")
    )
    parts = {
        "physics_floor": physics,
        "env_overhead": env - physics,
        "inference": ms["collect"] - env - ms.get("answers", 0.0) - ends,
        **{k: ms.get(k, 0.0) for k in PHASES[3:]},
        "total": ms["collect"] + ms["ppo_update"],
    }
    return {k: round(v, 2) for k, v in parts.items()}


def breakdown(
    seed: int = 0, rollouts: int = 5, methods: tuple[Method, ...] = ("ppo", "ane", "icm", "rnd")
) -> dict[str, Any]:
    """Where a rollout's time goes, per method, state observations, 8 envs, one torch thread:
    at the study settings (minibatch 16, two-stream returns) and at minibatch 128 for contrast,
    with the physics floor measured just before and just after each run (their mean is used).

    Returns:
        ``{"runs": {"METHOD/mbN": {phase: ms per rollout, ..., "total": ms}},
        "floor_steps_per_s": {"METHOD/mbN": steps/s}}``.
    """
    out: dict[str, Any] = {"runs": {}, "floor_steps_per_s": {}}
    with tempfile.TemporaryDirectory(prefix="ane-bench-breakdown-") as tmp:
        for batch in (16, 128):
            for method in methods:
                config = TrainConfig(
                    method=method,
                    obs="state",
                    task="ordering",
                    envs=8,
                    batch_size=batch,
                    steps=rollouts * 128 * 8,
                    seed=seed,
                    checkpoint_every=1000,
                    threads=1,  # as the sweeps run
                )
                key = f"{method}/mb{batch}"
                before = floors(seed)["state"]
                ms = _phase_ms(config, Path(tmp) / key.replace("/", "_"))
                rate = (before + floors(seed)["state"]) / 2
                out["floor_steps_per_s"][key] = round(rate, 1)
                out["runs"][key] = split_rollout(ms, config.n_steps * config.envs, rate)
    return out


def measure_frames(repeats: int) -> dict[str, float]:
    """Milliseconds of one 64x64 'fast' frame (scene update, render and read-back) with and
    without MSAA, on a fresh model in this process."""
    from curiosity.bench import time_per_call
    from curiosity.env.physics import ClevrPhysics
    from curiosity.env.placement import sample_positions
    from curiosity.env.render import SceneRenderer
    from curiosity.env.scene_xml import SceneOptions

    out = {}
    start = sample_positions(np.random.default_rng(0))
    for samples in (4, 0):
        physics = ClevrPhysics(SceneOptions(offscreen_size=64, multisamples=samples))
        physics.reset(start)
        renderer = SceneRenderer(physics.model, 64, "fast")
        frame = np.empty((64, 64, 3), np.uint8)

        def render(
            renderer: SceneRenderer = renderer, data: Any = physics.data, frame: np.ndarray = frame
        ) -> None:
            renderer.render(data, out=frame)

        out[f"frame_ms_msaa{samples}"] = round(time_per_call(render, repeats) * 1e3, 3)
        renderer.close()
    return out


ENVS = 8
"""Environments of every configuration of the steps/s table."""


def run(
    quick: bool = False, frames: int | None = None, seed: int = 0, vqa: str | None = None, **_: Any
) -> dict[str, Any]:
    """Steps/s per method x observation x vec env, with the floors and the ratios.

    Args:
        quick: Fewer configurations and rollouts.
        frames: Unused (the dataset suite's size argument).
        seed: Seed of every run.
        vqa: A VQA checkpoint, to also measure Ask & Explore with learned answers (``vqa`` and
            ``vqa-positions``, state policy and pixel policy).
    """
    from curiosity.provenance import usable_cpus

    rollouts = 3 if quick else 5
    methods: tuple[Method, ...] = ("ppo", "ane") if quick else METHODS
    out: dict[str, Any] = {
        "cores": usable_cpus(),
        "envs": ENVS,
        "n_steps": 128,
        "rollouts": rollouts,
        "frames": measure_frames(100 if quick else 400),
        "runs": {},
        "floor": {},
        "vs_floor": {},
        "startup_s": {},
    }
    with tempfile.TemporaryDirectory(prefix="ane-bench-train-") as tmp:
        for key, config in _configurations(methods, quick, rollouts, seed, vqa):
            obs = config.obs
            before = floors(seed)[obs]
            rate, startup = _rate(config, Path(tmp) / key.replace("/", "_"))
            floor = (before + floors(seed)[obs]) / 2
            out["runs"][key] = round(rate, 1)
            out["floor"][key] = round(floor, 1)
            out["vs_floor"][key] = round(rate / floor, 3)
            out["startup_s"][key] = round(startup, 2)
    out["batched_vs_reference"], out["vs_ppo_same_path"] = _ratios(out["vs_floor"])
    out["breakdown"] = breakdown(seed=seed, rollouts=rollouts, methods=methods)
    return out


def _configurations(
    methods: tuple[Method, ...], quick: bool, rollouts: int, seed: int, vqa: str | None
) -> Iterator[tuple[str, TrainConfig]]:
    """``(name/obs/path, config)`` of every configuration measured, in order."""
    variants: list[tuple[Method, str]] = [(m, "oracle") for m in methods]
    if vqa is not None:  # learned answers: reference path for the state policy only
        variants += [("ane", "vqa"), ("ane", "vqa-positions")]
    for obs in ("state", "pixels"):
        for method, answers in variants:
            for vec in ("dummy", "batched"):
                if vec == "dummy" and (
                    quick and method != "ppo" or answers != "oracle" and obs == "pixels"
                ):
                    continue
                config = TrainConfig(
                    method=method,
                    obs=obs,
                    envs=ENVS,
                    answers=answers,
                    vqa_checkpoint=vqa if answers != "oracle" else None,
                    steps=rollouts * 128 * ENVS,
                    seed=seed,
                    vec_env=vec,
                    checkpoint_every=1000,
                )
                name = method if answers == "oracle" else f"{method}-{answers}"
                yield f"{name}/{obs}/{'reference' if vec == 'dummy' else 'batched'}", config


def _ratios(relative: dict[str, float]) -> tuple[dict[str, float], dict[str, float]]:
    """The batched path's speed-up over the reference path, and each method's rate against
    PPO's on the same path, from the rates relative to their own floors (``vs_floor``)."""
    speedup, vs_ppo = {}, {}
    for key, rate in relative.items():
        name, obs, vec = key.split("/")
        reference = relative.get(f"{name}/{obs}/reference")
        if vec == "batched" and reference:
            speedup[f"{name}/{obs}"] = round(rate / reference, 2)
        ppo = relative.get(f"ppo/{obs}/{vec}")
        if ppo and name != "ppo":
            vs_ppo[key] = round(rate / ppo, 3)
    return speedup, vs_ppo
