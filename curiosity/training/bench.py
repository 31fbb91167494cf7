"""Benchmark of full training (``ane bench --suite training``): environment steps per second of
PPO with each method, pixel and state observations, one and several envs.

Each configuration trains for a few rollouts in a temporary directory; the figure is the
steady rate (the first rollout, which includes start-up, is dropped): collection and the PPO
and curiosity updates together, as in ``metrics.csv``.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from curiosity.training import rundir
from curiosity.training.config import TrainConfig
from curiosity.training.run import train

METHODS = ("ppo", "ane", "ane-icm", "icm", "rnd")


def _rate(config: TrainConfig, folder: Path) -> float:
    train(config, folder, force=True, progress=False)
    rows = rundir.read_metrics(folder / rundir.METRICS)
    return float(np.mean([r["steps_per_s"] for r in rows[1:]]))


def run(quick: bool = False, frames: int | None = None, seed: int = 0,
        vqa: str | None = None, **_: Any) -> dict[str, Any]:  # fmt: skip
    """Steps/s per method x observation x envs, and the overhead of each bonus over PPO.

    Args:
        quick: Fewer configurations and rollouts.
        frames: Unused (the dataset suite's size argument).
        seed: Seed of every run.
        vqa: A VQA checkpoint, to also measure Ask & Explore with learned answers.
    """
    rollouts = 2 if quick else 4
    envs_list = (8,) if quick else (1, 8)
    methods = ("ppo", "ane") if quick else METHODS
    out: dict[str, Any] = {"rollouts": rollouts, "n_steps": 128, "runs": {}}
    with tempfile.TemporaryDirectory(prefix="ane-bench-train-") as tmp:
        for obs in ("state", "pixels"):
            for envs in envs_list:
                variants = [(m, "oracle") for m in methods]
                if vqa is not None:
                    variants.append(("ane", "vqa"))
                for method, answers in variants:
                    config = TrainConfig(method=method, obs=obs, envs=envs, answers=answers,
                                         vqa_checkpoint=vqa if answers == "vqa" else None,
                                         steps=rollouts * 128 * envs, seed=seed,
                                         checkpoint_every=1000)  # fmt: skip
                    key = f"{method}{'-vqa' if answers == 'vqa' else ''}/{obs}/envs{envs}"
                    out["runs"][key] = round(_rate(config, Path(tmp) / key.replace("/", "_")), 1)
    overhead = {}
    for key, rate in out["runs"].items():
        method, obs, envs = key.split("/")
        base = out["runs"].get(f"ppo/{obs}/{envs}")
        if base and method != "ppo":
            overhead[key] = round(base / rate - 1.0, 3)
    out["overhead_vs_ppo"] = overhead
    return out
