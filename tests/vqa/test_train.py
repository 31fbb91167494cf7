"""Training runs: the run folder, the checkpoint format, reproducibility, resume, refusals."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest
import torch

from tests.vqa.helpers import tiny_config, trained_run
from vqa.dataset.torch_data import FrameQADataset
from vqa.evaluation.evaluate import predict_rows
from vqa.training.checkpoint import FORMAT, load_checkpoint, model_from_checkpoint, save_checkpoint
from vqa.training.train import TrainConfig, train


@pytest.fixture(scope="module")
def run_dir(small_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return trained_run(small_dataset, tmp_path_factory.getbasetemp())


def _weights(path: Path) -> dict[str, torch.Tensor]:
    return torch.load(path, weights_only=True)["state_dict"]


def _same(a: dict[str, torch.Tensor], b: dict[str, torch.Tensor]) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_run_folder_and_plain_checkpoint(run_dir: Path) -> None:
    for name in ("best.pt", "last.pt", "config.json", "metrics.csv", "metadata.json"):
        assert (run_dir / name).is_file(), name
    assert any((run_dir / "tb").glob("events.out.tfevents.*"))
    data = torch.load(run_dir / "best.pt", weights_only=True)  # plain types only
    assert data["format"] == FORMAT and data["format_version"] == 1
    assert data["model_kwargs"]["cnn_channels"] == 8
    assert data["vocab"]["question_token_to_idx"]["<NULL>"] == 0
    assert data["vocab"]["answer_token_to_idx"] == {
        "<NULL>": 0,
        "<START>": 1,
        "<END>": 2,
        "<UNK>": 3,
        "no": 4,
        "yes": 5,
    }
    assert data["train_config"]["lr"] == 2e-3 and data["train_config"]["seed"] == 3
    assert set(data["dataset"]) >= {"path", "size", "mtime", "config", "seed", "git_commit"}
    assert json.loads(data["dataset"]["config"])["frames"] == 150
    assert data["provenance"]["versions"]["torch"]
    history = data["metrics"]["history"]
    assert data["metrics"]["best_val_acc"] == max(h["val_acc"] for h in history)
    last = torch.load(run_dir / "last.pt", weights_only=True)
    assert last["resume"]["epoch"] == 2 and "optimizer" in last["resume"]
    rows = list(csv.DictReader((run_dir / "metrics.csv").open()))
    assert [int(r["epoch"]) for r in rows] == [1, 2]
    assert {"val_acc", "train_loss", "train_rows_per_s"} <= set(rows[0])
    meta = json.loads((run_dir / "metadata.json").read_text())
    assert meta["stop_reason"] == "epochs" and meta["train_rows_per_s"] > 0
    assert TrainConfig.from_dict(json.loads((run_dir / "config.json").read_text())).lr == 2e-3


def test_save_load_gives_identical_predictions(
    run_dir: Path, small_dataset: Path, tmp_path: Path
) -> None:
    data = load_checkpoint(run_dir / "best.pt")
    model = model_from_checkpoint(data)
    val = FrameQADataset(small_dataset, split="val")
    first = predict_rows(model, val)
    # best.pt is the model that scored the recorded best validation accuracy
    assert float((first["pred"] == first["answer"]).mean()) == pytest.approx(
        data["metrics"]["best_val_acc"], abs=1e-5
    )
    save_checkpoint(
        tmp_path / "copy.pt",
        {k: v for k, v in data.items() if k not in ("format", "format_version")},
    )
    again = predict_rows(model_from_checkpoint(load_checkpoint(tmp_path / "copy.pt")), val)
    assert (again["pred"] == first["pred"]).all()
    assert again["prob"].tolist() == first["prob"].tolist()


def test_same_seed_gives_identical_weights(small_dataset: Path, tmp_path: Path) -> None:
    for name, seed in (("a", 5), ("b", 5), ("c", 6)):
        train(tiny_config(small_dataset, tmp_path / name, epochs=1, seed=seed), show_progress=False)
    a, b, c = (_weights(tmp_path / n / "last.pt") for n in "abc")
    assert _same(a, b)
    assert not _same(a, c)


def test_resume_continues_exactly(small_dataset: Path, tmp_path: Path) -> None:
    straight = tiny_config(small_dataset, tmp_path / "straight", epochs=2, eval_every=3)
    train(straight, show_progress=False)

    def interrupt(row: dict) -> None:
        if row["step"] == 6:  # mid-epoch (8 steps per epoch)
            raise KeyboardInterrupt

    stopped = tiny_config(small_dataset, tmp_path / "stopped", epochs=2, eval_every=3)
    with pytest.raises(KeyboardInterrupt):
        train(stopped, show_progress=False, on_eval=interrupt)
    assert torch.load(tmp_path / "stopped" / "last.pt", weights_only=True)["resume"]["step"] == 6
    summary = train(stopped, resume=True, show_progress=False)
    assert summary["steps"] == 16
    assert _same(
        _weights(tmp_path / "straight" / "last.pt"), _weights(tmp_path / "stopped" / "last.pt")
    )
    history = torch.load(tmp_path / "stopped" / "last.pt", weights_only=True)["metrics"]["history"]
    assert [h["step"] for h in history] == [3, 6, 9, 12, 15, 16]


def test_refusals_and_clear_errors(run_dir: Path, small_dataset: Path, tmp_path: Path) -> None:
    config = TrainConfig.from_dict(json.loads((run_dir / "config.json").read_text()))
    with pytest.raises(FileExistsError, match="--force"):
        train(config, show_progress=False)
    with pytest.raises(ValueError, match=r"cannot resume with a different lr \(0.002 -> 0.01\)"):
        train(TrainConfig.from_dict({**config.to_dict(), "lr": 0.01}), resume=True)
    with pytest.raises(FileNotFoundError, match="cannot resume"):
        train(tiny_config(small_dataset, tmp_path / "none"), resume=True)
    with pytest.raises(ValueError, match="no rows of"):
        train(tiny_config(small_dataset, tmp_path / "zero", families=("zero_hop",)))
    with pytest.raises(ValueError, match="unknown training config fields"):
        TrainConfig.from_dict({"data": "x", "out": "y", "learning_rate": 1})
    with pytest.raises(ValueError, match="amp"):
        TrainConfig(data="x", out="y", amp="fp16")
    forced = train(tiny_config(small_dataset, tmp_path / "forced", epochs=1), show_progress=False)
    again = train(
        tiny_config(small_dataset, tmp_path / "forced", epochs=1), force=True, show_progress=False
    )
    assert forced["best_val_acc"] == again["best_val_acc"]


@pytest.mark.parametrize("name", ["keypoints", "positions"])
def test_keypoint_recipe_with_auxiliary_positions_trains_the_position_head(
    name: str, small_dataset: Path, tmp_path: Path
) -> None:
    from vqa.dataset.torch_data import collate_frames
    from vqa.model import CnnLstm
    from vqa.training.train import RECIPES

    recipe = {
        **RECIPES[name],
        "cnn_channels": 8,
        "keypoints": 5,
        "wordvec_dim": 16,
        "rnn_dim": 16,
        "fc_dims": (32,),
    }
    if name == "positions":
        assert RECIPES[name]["position_hidden"] == (256, 256)
        assert RECIPES[name]["position_features"] and RECIPES[name]["position_detach"]
        recipe["position_hidden"] = (16,)
    config = tiny_config(small_dataset, tmp_path / "kp", **{**recipe, "epochs": 10, "lr": 1e-2})
    summary = train(config, show_progress=False)
    stored = load_checkpoint(tmp_path / "kp" / "last.pt")
    kwargs = stored["model_kwargs"]
    assert kwargs["image_head"] == "keypoints" and kwargs["fusion"] == "product"
    assert kwargs["position_outputs"] == 10 and summary["model_kwargs"] == kwargs
    assert kwargs["position_features"] == (name == "positions")
    assert kwargs["position_hidden"] == ([16] if name == "positions" else [])
    trained = model_from_checkpoint(stored).eval()
    torch.manual_seed(config.seed)
    initial = CnnLstm(**kwargs).eval()
    data = FrameQADataset(small_dataset, split="train")
    batch = collate_frames([data[i] for i in range(len(data))])
    target = batch["positions"].flatten(1)
    assert target.shape == (len(data), 10) and float(target.abs().max()) < 1.0

    def mse(model: torch.nn.Module) -> float:
        with torch.no_grad():
            features = model.encode_images(batch["image"])
            return float(torch.nn.functional.mse_loss(model.predict_positions(features), target))

    assert mse(trained) < 0.6 * mse(initial)  # an untrained head would stay where it started
    with pytest.raises(ValueError, match="aux_positions"):
        TrainConfig(data="x", out="y", aux_positions=-1)
    with pytest.raises(ValueError, match="comes with the auxiliary position loss"):
        TrainConfig(data="x", out="y").replace(position_features=True)
    with pytest.raises(ValueError, match="position_hidden sizes"):
        TrainConfig(data="x", out="y", aux_positions=1.0).replace(position_hidden=(0,))


@pytest.mark.parametrize("name", ["keypoints", "positions", "refined", "relational", "grounded"])
def test_the_benchmark_measures_the_recipe_models(name: str) -> None:
    from vqa.bench import ARCHITECTURES, KEYPOINTS, POSITIONS, RELATIONAL
    from vqa.training.train import RECIPES

    refined = ARCHITECTURES["refined recipe (positions + glimpse refiner 15)"]
    grounded = ARCHITECTURES["grounded recipe (relational + glimpse refiner 15)"]
    expected = {
        "keypoints": KEYPOINTS,
        "positions": POSITIONS,
        "refined": refined,
        "relational": RELATIONAL,
        "grounded": grounded,
    }[name]
    kwargs = TrainConfig(data="x", out="y").replace(**RECIPES[name]).model_kwargs(47, 64, 5)
    assert {k: kwargs[k] for k in expected} == expected
    defaults = TrainConfig(data="x", out="y").model_kwargs(47, 64, 5)
    assert {k: defaults[k] for k in expected} != expected  # the recipe changes the baseline


def test_cosine_schedule_follows_the_planned_steps(small_dataset: Path, tmp_path: Path) -> None:
    config = tiny_config(small_dataset, tmp_path / "cos", epochs=3, lr=1e-2, lr_schedule="cosine")
    summary = train(config, show_progress=False)
    history = load_checkpoint(tmp_path / "cos" / "last.pt")["metrics"]["history"]
    total = summary["steps"]  # every planned step ran (no early stop in 3 epochs)
    assert total == 3 * -(-summary["train_frames"] // config.batch_frames)
    lrs = [h["lr"] for h in history]
    assert lrs == sorted(lrs, reverse=True) and lrs[0] < 1e-2
    assert lrs[-1] == pytest.approx(1e-2 * 0.5 * (1 + math.cos(math.pi * (total - 1) / total)))
    with pytest.raises(ValueError, match="lr_schedule"):
        TrainConfig(data="x", out="y", lr_schedule="step")
