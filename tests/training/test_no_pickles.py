"""Run directories hold no pickles: a run directory from elsewhere whose files would run code
when unpickled is refused or read without unpickling (issue: nothing runs code from a file)."""

from __future__ import annotations

import base64
import json
import pathlib
import pickle
import zipfile
from pathlib import Path

import pytest
import torch

from curiosity.io.tree import load_tree, save_tree
from curiosity.training.config import TrainConfig
from curiosity.training.evaluate import evaluate
from curiosity.training.run import train
from tests.training.helpers import TINY, metric_rows, policy_params


class _Payload:
    """Unpickling this creates a marker file (what an attacker's payload would do)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple:
        return (pathlib.Path.touch, (self.marker,))


def _poison_policy(policy: Path, marker: Path) -> None:
    """Put a pickled payload into the serialized fields of an SB3 policy.zip's data."""
    with zipfile.ZipFile(policy) as z:
        members = {name: z.read(name) for name in z.namelist()}
    data = json.loads(members["data"])
    blob = base64.b64encode(pickle.dumps(_Payload(marker))).decode()
    for key in ("lr_schedule", "clip_range", "observation_space"):
        data[key] = {":type:": "<class 'function'>", ":serialized:": blob}
    members["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(policy, "w") as z:
        for name, content in members.items():
            z.writestr(name, content)


def test_malicious_run_directory_runs_nothing(tmp_path: Path) -> None:
    run = tmp_path / "run"
    train(TrainConfig(method="ane", obs="state", **TINY), run, progress=False)
    marker = tmp_path / "pwned"
    assert pickle.loads(pickle.dumps(_Payload(marker))) is None and marker.exists()  # it works
    marker.unlink()
    for policy in (run / "policy.zip", run / "checkpoint" / "policy.zip"):
        _poison_policy(policy, marker)
    assert 0.0 <= evaluate(run, episodes=2)["success_rate"] <= 1.0
    longer = TrainConfig(method="ane", obs="state", **{**TINY, "steps": 96})
    assert train(longer, run, resume=True, progress=False)["timesteps"] == 96
    assert not marker.exists()
    # A checkpoint of the pickled format of earlier versions is refused, not loaded.
    checkpoint = run / "checkpoint"
    (checkpoint / "state.json").unlink()
    (checkpoint / "state.pkl").write_bytes(pickle.dumps({"x": _Payload(marker)}))
    with pytest.raises(ValueError, match="older version"):
        train(longer, run, resume=True, progress=False)
    assert not marker.exists()


def test_checkpoint_files_are_json_and_plain_arrays(tmp_path: Path) -> None:
    run = tmp_path / "run"
    train(TrainConfig(method="rnd", obs="state", **TINY), run, progress=False)
    files = sorted(p.name for p in (run / "checkpoint").iterdir())
    assert files == ["policy.zip", "state.json", "state.npz"]
    state = load_tree(run / "checkpoint" / "state")
    assert state["timesteps"] == 64 and len(state["envs"]["batched"]["worlds"]) == 2
    assert isinstance(state["rng"]["torch"], torch.Tensor)


def test_resume_on_the_reference_vec_env(tmp_path: Path) -> None:
    """The reference path's per-env snapshots (Monitor, TimeLimit, env) are JSON too."""
    config = {**TINY, "vec_env": "dummy", "max_episode_steps": 6}
    long = TrainConfig(method="ane-icm", obs="state", **{**config, "steps": 128})
    train(long, tmp_path / "whole", progress=False)
    train(TrainConfig(method="ane-icm", obs="state", **config), tmp_path / "half", progress=False)
    train(long, tmp_path / "half", resume=True, progress=False)
    assert metric_rows(tmp_path / "whole") == metric_rows(tmp_path / "half")
    pa, pb = policy_params(tmp_path / "whole"), policy_params(tmp_path / "half")
    assert all(torch.equal(pa[k], pb[k]) for k in pa)


def test_tree_round_trip_and_corrupt_files(tmp_path: Path) -> None:
    import numpy as np

    tree = {
        "a": (1, [2.5, None], {"b": np.arange(3)}),
        7: torch.ones(2),
        "__x": "y",
        "big": 2**100,
        "flag": True,
    }
    save_tree(tmp_path / "t", tree)
    back = load_tree(tmp_path / "t")
    assert back["a"][0] == 1 and isinstance(back["a"], tuple) and back["a"][1] == [2.5, None]
    assert np.array_equal(back["a"][2]["b"], np.arange(3)) and torch.equal(back[7], torch.ones(2))
    assert back["__x"] == "y" and back["big"] == 2**100 and back["flag"] is True
    (tmp_path / "t.json").write_text("{not json")
    from curiosity.io.tree import TreeError

    with pytest.raises(TreeError):
        load_tree(tmp_path / "t")
    with pytest.raises(TypeError):
        save_tree(tmp_path / "u", {"f": object()})
