"""The benchmark's breakdown of a rollout: stopwatches that are off unless started, every phase
of a real tiny run timed, and the split of the stopwatches into the breakdown's parts."""

from __future__ import annotations

from pathlib import Path

import pytest

from curiosity import timing
from curiosity.training.bench import PHASES, _phase_ms, split_rollout
from curiosity.training.config import TrainConfig


def test_stopwatches_are_off_unless_started() -> None:
    with timing.timed("x"):
        pass
    assert timing.totals() == {}
    timing.start()
    with timing.timed("x"):
        with timing.timed("y"):
            pass
    totals = timing.stop()
    assert set(totals) == {"x", "y"} and totals["x"] >= totals["y"] >= 0.0
    assert timing.totals() == {}


def test_split_rollout_subtracts_the_inner_phases_and_the_floor() -> None:
    ms = {
        "collect": 100.0,
        "env": 60.0,
        "answers": 5.0,
        "intrinsic_reward": 2.0,
        "gae": 1.0,
        "critic_update": 7.0,
        "module_update": 0.0,
        "ppo_update": 40.0,
    }
    parts = split_rollout(ms, steps=1000, floor=50_000.0)  # 20 ms of physics
    assert parts["physics_floor"] == 20.0 and parts["env_overhead"] == 40.0
    assert parts["inference"] == pytest.approx(100 - 60 - 5 - 2 - 1 - 7)
    assert parts["total"] == 140.0
    assert sum(parts[k] for k in PHASES) == pytest.approx(parts["total"])


@pytest.mark.parametrize(
    ("method", "timed"),
    [
        ("ane", {"collect", "env", "answers", "gae", "critic_update", "ppo_update"}),
        (
            "icm",
            {
                "collect",
                "env",
                "intrinsic_reward",
                "gae",
                "critic_update",
                "module_update",
                "ppo_update",
            },
        ),
    ],
)
def test_a_tiny_run_times_every_phase_of_its_method(
    method: str, timed: set[str], tmp_path: Path
) -> None:
    config = TrainConfig(
        method=method,
        obs="state",
        task="ordering",
        rung="r1",
        envs=2,
        n_steps=32,
        steps=128,
        hidden=32,
        pool_size=32,
        seed=0,
        checkpoint_every=100,
        threads=1,
    )
    ms = _phase_ms(config, tmp_path / "run")
    assert timed <= set(ms), sorted(timed - set(ms))
    assert all(ms[k] > 0.0 for k in timed)
    assert ms["collect"] > ms["env"]  # the env's steps are inside the collection
    assert timing.totals() == {}  # and the stopwatches are off again
