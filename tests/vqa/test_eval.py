"""Evaluation: metric helpers on hand-checked cases, the report against a brute-force
recomputation, the command line and its errors."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from curiosity.lang import parse_question, relation_holds, relation_triples
from curiosity.lang.scene import COLORS
from tests.vqa.helpers import TINY_MODEL, trained_run
from vqa.dataset.config import GenerateConfig
from vqa.dataset.generate import generate
from vqa.evaluation.boundary import sector_margin
from vqa.evaluation.evaluate import evaluate, write_report
from vqa.evaluation.metrics import precision_recall_f1
from vqa.model import CnnLstm
from vqa.training.checkpoint import load_checkpoint, model_from_checkpoint, save_checkpoint
from vqa.vocab import VocabularyError, build_vocabulary, language_vocabulary


@pytest.fixture(scope="module")
def run_dir(small_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return trained_run(small_dataset, tmp_path_factory.getbasetemp())


def test_answers_are_the_and_of_the_triples(small_dataset: Path) -> None:
    """What the boundary analysis relies on: one object per colour, answer = AND of triples."""
    with h5py.File(small_dataset, "r") as f:
        programs = [p.decode() if isinstance(p, bytes) else p for p in f["programs"][()]]
        rows = range(0, f["qa/frame"].shape[0], 7)
        for r in rows:
            frame, q = int(f["qa/frame"][r]), int(f["qa/question"][r])
            positions = f["positions"][frame].astype(np.float64)
            triples = relation_triples(programs[f["questions/program"][q]])
            assert triples
            expected = all(
                relation_holds(positions[COLORS.index(a)], positions[COLORS.index(t)], rel)
                for a, rel, t in triples
            )
            assert expected == bool(f["qa/answer"][r])


def test_sector_margin_hand_cases() -> None:
    axis = np.array([[1.0, 0.0]] * 4)
    points = np.array([[0.5, 0.0], [0.0, 0.5], [0.9, 0.0], [0.68, 0.0]])
    # inside: 0.2 to the arc (the edge ray is 0.5 sin 53.13 = 0.4 away); (0, 0.5) is 0.3 from
    # the ray at 53.13 degrees; (0.9, 0) is 0.2 beyond the arc; (0.68, 0) 0.02 inside it
    np.testing.assert_allclose(sector_margin(points, axis), [0.2, 0.3, 0.2, 0.02], atol=1e-9)
    rotated = sector_margin(np.array([[0.0, -0.5]]), np.array([[0.0, -1.0]]))  # "behind"
    assert rotated[0] == pytest.approx(0.2)
    far_side = sector_margin(np.array([[-1.0, 0.0]]), np.array([[1.0, 0.0]]))
    assert far_side[0] == pytest.approx(1.0)  # nearest boundary point: the sector's apex


def test_precision_recall_f1_hand_case() -> None:
    out = precision_recall_f1(
        np.array([1, 1, 0, 0, 1, 0], bool), np.array([1, 0, 1, 0, 1, 0], bool)
    )
    assert (out["tp"], out["fp"], out["fn"], out["tn"]) == (2, 1, 1, 2)
    assert out["precision"] == pytest.approx(2 / 3, abs=1e-5)
    assert out["recall"] == pytest.approx(2 / 3, abs=1e-5) and out["f1"] == pytest.approx(
        2 / 3, abs=1e-5
    )
    none = precision_recall_f1(np.zeros(3, bool), np.zeros(3, bool))
    assert none["precision"] is None and none["recall"] is None and none["f1"] is None
    wrong = precision_recall_f1(np.array([1, 0], bool), np.array([0, 1], bool))
    assert wrong["f1"] == 0.0


def test_report_matches_a_brute_force_recount(
    run_dir: Path, small_dataset: Path, tmp_path: Path
) -> None:
    report = evaluate(run_dir / "best.pt", small_dataset, split="test", batch_frames=7)
    data = load_checkpoint(run_dir / "best.pt")
    model = model_from_checkpoint(data)
    with h5py.File(small_dataset, "r") as f:
        split, frame_rows = f["split"][()], f["frame_rows"][()]
        test_frames = np.flatnonzero(split == 2)
        rows = np.concatenate([np.arange(frame_rows[i], frame_rows[i + 1]) for i in test_frames])
        q = f["qa/question"][()][rows]
        frames = f["qa/frame"][()][rows]
        answer = f["qa/answer"][()][rows].astype(bool)
        answer_next = f["qa/answer_next"][()][rows]
        tokens = torch.from_numpy(f["questions/tokens"][()][q].astype(np.int64))
        images = torch.from_numpy(f["images"][()]).permute(0, 3, 1, 2)
        family = f["questions/family"][()][q]
        train_rows = np.concatenate(
            [np.arange(frame_rows[i], frame_rows[i + 1]) for i in np.flatnonzero(split == 0)]
        )
        train_family = f["questions/family"][()][f["qa/question"][()][train_rows]]
        train_answer = f["qa/answer"][()][train_rows]
    with torch.no_grad():
        pred = model(images[frames], tokens).argmax(1).numpy().astype(bool)
        has = answer_next >= 0
        pred_next = model(images[frames[has] + 1], tokens[has]).argmax(1).numpy().astype(bool)
    assert report["rows"] == len(rows) and report["frames"] == len(test_frames)
    assert report["accuracy"]["overall"]["acc"] == pytest.approx((pred == answer).mean(), abs=1e-5)
    majority = {k: train_answer[train_family == k].mean() >= 0.5 for k in range(3)}
    baseline = np.mean([answer[i] == majority[family[i]] for i in range(len(rows))])
    assert report["accuracy"]["majority_baseline"] == pytest.approx(baseline, abs=1e-5)
    flips = precision_recall_f1(pred[has] != pred_next, answer[has] != (answer_next[has] == 1))
    assert report["flip"]["overall"] == flips
    assert report["transitions"] == int(has.sum())
    c = report["confusion"]["overall"]
    assert (c["tp"], c["fn"]) == (int((pred & answer).sum()), int((~pred & answer).sum()))
    assert sum(v["n"] for v in report["accuracy"]["per_family"].values()) == len(rows)
    one = report["accuracy"]["per_colour_pair"]["one_hop"]
    assert sum(v["n"] for v in one.values()) == report["accuracy"]["per_family"]["one_hop"]["n"]
    assert all("/" in k and k.split("/")[0] != k.split("/")[1] for k in one)
    bins = report["boundary"]["per_family"]["two_hop"]["margin_bins"]
    assert sum(b["n"] for b in bins) == report["accuracy"]["per_family"]["two_hop"]["n"]
    paths = write_report(report, tmp_path / "eval")
    assert [p.name for p in paths] == ["eval.json", "eval.txt", "eval.png"]
    assert json.loads(paths[0].read_text())["rows"] == len(rows)
    assert "flip detection" in paths[1].read_text() and paths[2].stat().st_size > 10_000
    assert math.isfinite(report["timing"]["answers_per_s"])


def test_vocabulary_mismatch_names_the_words(small_dataset: Path, tmp_path: Path) -> None:
    words = [
        t
        for t in language_vocabulary().token_to_idx
        if t not in ("purple", "cyan") and "<" not in t
    ]
    vocab = build_vocabulary(words)
    model = CnnLstm(len(vocab), **TINY_MODEL)
    path = tmp_path / "small-vocab.pt"
    save_checkpoint(
        path,
        {
            "model_kwargs": model.kwargs,
            "state_dict": model.state_dict(),
            "vocab": json.loads(vocab.to_json()),
        },
    )
    with pytest.raises(VocabularyError, match="'purple', 'cyan'|'cyan', 'purple'"):
        evaluate(path, small_dataset)


def _ane(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "curiosity.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_command_line(
    run_dir: Path, small_dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from curiosity.cli import main

    result = _ane(
        "eval-vqa",
        str(run_dir),
        "--data",
        str(small_dataset),
        "--families",
        "1,2",
        "--out",
        str(tmp_path / "report"),
        "--no-progress",
        "--threads",
        "1",
    )
    assert result.returncode == 0, result.stderr
    assert "flip detection" in result.stdout and "per colour pair (one_hop" in result.stdout
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["families"] == ["one_hop", "two_hop"]
    small = tmp_path / "small32.h5"
    generate(
        GenerateConfig(frames=12, questions_per_frame=2, resolution=32, seed=1),
        small,
        workers=1,
        show_progress=False,
    )
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"\0" * 100)
    cases = [
        ((str(tmp_path / "nothing.pt"), "--data", str(small_dataset)), "no such checkpoint"),
        ((str(junk), "--data", str(small_dataset)), "not a readable VQA checkpoint"),
        ((str(run_dir), "--data", str(small)), "trained on 64x64"),
        ((str(run_dir), "--data", str(small_dataset), "--families", "0"), "no rows of"),
        ((str(run_dir), "--data", str(tmp_path / "missing.h5")), "no such dataset"),
    ]
    for args, message in cases:  # in-process: the same one-line error path, without a start-up
        assert main(["eval-vqa", *args, "--no-progress"]) == 2, args
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err, err
    assert (
        main(["train-vqa", "--data", str(small_dataset), "--out", str(run_dir), "--no-progress"])
        == 2
    )
    assert "--force" in capsys.readouterr().err


TINY_TRAIN_VQA = [
    "--cnn-channels",
    "8",
    "--keypoints",
    "4",
    "--rnn-dim",
    "16",
    "--wordvec-dim",
    "16",
    "--fc-dims",
    "16",
    "--epochs",
    "1",
    "--threads",
    "1",
]
"""``ane train-vqa`` flags of a tiny model trained for one epoch on one thread."""


def test_train_vqa_recipe_sets_defaults_and_explicit_options_win(
    small_dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from curiosity.cli import main

    out = tmp_path / "recipe"
    args = [
        "train-vqa",
        "--data",
        str(small_dataset),
        "--out",
        str(out),
        "--recipe",
        "keypoints",
        *TINY_TRAIN_VQA,
        "--workers",
        "0",
        "--no-progress",
    ]
    assert main(args) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["image_head"] == "keypoints" and config["fusion"] == "product"
    assert config["aux_positions"] == 10.0 and config["coords"] is True
    assert config["cnn_channels"] == 8 and config["keypoints"] == 4  # explicit beats the recipe
    assert (
        main(["train-vqa", "--out", str(out), "--resume", "--recipe", "keypoints", "--no-progress"])
        == 2
    )
    assert "--recipe applies to a new run" in capsys.readouterr().err
    ablation = [
        "train-vqa",
        "--data",
        str(small_dataset),
        "--out",
        str(tmp_path / "ablation"),
        "--recipe",
        "positions",
        "--no-position-detach",
        "--aux-hidden",
        "8",
        *TINY_TRAIN_VQA,
        "--no-progress",
    ]
    assert main(ablation) == 0
    config = json.loads((tmp_path / "ablation" / "config.json").read_text())
    assert config["position_features"] and not config["position_detach"]
    assert config["position_hidden"] == [8] and config["epochs"] == 1
    bad = [
        "train-vqa",
        "--data",
        str(small_dataset),
        "--out",
        str(tmp_path / "bad"),
        "--recipe",
        "positions",
        "--aux-positions",
        "0",
        "--no-progress",
    ]
    assert main(bad) == 2
    err = capsys.readouterr().err
    assert "comes with the auxiliary position loss" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "bad" / "config.json").exists()


def _constant_position_model(positions: np.ndarray, hidden: list[int]) -> CnnLstm:
    """A keypoint model whose position head outputs ``positions`` ((N, 2)) for every frame."""
    torch.manual_seed(0)
    model = CnnLstm(
        len(language_vocabulary()),
        **{
            **TINY_MODEL,
            "image_head": "keypoints",
            "cnn_layers": 2,
            "keypoints": 4,
            "position_outputs": positions.size,
            "position_hidden": hidden,
        },
    )
    last = [m for m in model.position_head.modules() if isinstance(m, torch.nn.Linear)][-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.copy_(torch.from_numpy(positions.reshape(-1)))
    return model.eval()


def test_the_positions_executor_answers_exactly_on_the_predicted_positions(
    small_dataset: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from curiosity.cli import main
    from curiosity.lang import GroundTruthAnswerer, SceneBatch
    from vqa.answerer import PositionAnswerer, VQAAnswerer

    with h5py.File(small_dataset, "r") as f:
        fixed = f["positions"][7][:, :2].astype(np.float64)  # frame 7's true table (x, y)
        frames = f["images"][:5]
        texts = [t.decode() for t in f["questions/text"][()]]
    model = _constant_position_model(fixed, [8])
    vocab = language_vocabulary()
    answerer = PositionAnswerer(VQAAnswerer(model, vocab))
    assert answerer.requires == frozenset({"frames"})
    np.testing.assert_allclose(
        answerer.vqa.positions(SceneBatch(frames=frames)),
        np.broadcast_to(fixed, (5, 5, 2)),
        atol=1e-6,
    )
    questions = [parse_question(t) for t in texts[:40]]
    truth = GroundTruthAnswerer().answer(questions, SceneBatch(positions=fixed))
    out = answerer.answer([q.text for q in questions], SceneBatch(frames=frames))
    assert out.shape == (5, 40) and out.dtype == np.bool_
    assert (out == truth).all() and answerer.answer([], SceneBatch(frames=frames)).shape == (5, 0)

    path = tmp_path / "constant.pt"
    save_checkpoint(
        path,
        {
            "model_kwargs": model.kwargs,
            "state_dict": model.state_dict(),
            "vocab": json.loads(vocab.to_json()),
        },
    )
    report = evaluate(path, small_dataset, split="all", executor="positions")
    with h5py.File(small_dataset, "r") as f:
        row_q, row_a = f["qa/question"][()], f["qa/answer"][()]
    expected = GroundTruthAnswerer().answer(
        [parse_question(texts[q]) for q in np.unique(row_q)], SceneBatch(positions=fixed)
    )[0]
    predicted = expected[np.searchsorted(np.unique(row_q), row_q)]
    assert report["executor"] == "positions" and report["rows"] == len(row_q)
    assert report["accuracy"]["overall"]["acc"] == round((predicted == row_a).mean(), 5)
    yes = row_a == 1
    assert report["confusion"]["overall"] == {
        "tp": int((predicted & yes).sum()),
        "fp": int((predicted & ~yes).sum()),
        "fn": int((~predicted & yes).sum()),
        "tn": int((~predicted & ~yes).sum()),
    }
    flips = report["flip"]["overall"]
    assert flips["tp"] == flips["fp"] == 0  # the same positions on every frame: never a flip
    with h5py.File(small_dataset, "r") as f:  # the error of a constant prediction, exactly
        every = f["positions"][()]  # split "all": every frame has rows
        cm = 100 * np.linalg.norm(every[:, :, :2] - fixed, axis=-1)
    located = report["positions"]
    assert located["frames"] == len(every) and "coarse" not in located
    assert located["mean_cm"] == pytest.approx(cm.mean(), abs=1e-3)
    assert located["median_cm"] == pytest.approx(np.median(cm), abs=1e-3)

    plain = CnnLstm(len(vocab), **TINY_MODEL)
    bare = tmp_path / "bare.pt"
    save_checkpoint(
        bare,
        {
            "model_kwargs": plain.kwargs,
            "state_dict": plain.state_dict(),
            "vocab": json.loads(vocab.to_json()),
        },
    )
    assert (
        main(
            [
                "eval-vqa",
                str(bare),
                "--data",
                str(small_dataset),
                "--executor",
                "positions",
                "--no-progress",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert "has no position head" in err and len(err.strip().splitlines()) == 1
    with pytest.raises(ValueError, match="no position head"):
        PositionAnswerer(VQAAnswerer(plain, vocab))
    with pytest.raises(ValueError, match="unknown executor"):
        evaluate(path, small_dataset, executor="oracle")

    from curiosity.training.answerers import make_answerer

    plugin = make_answerer("vqa-positions", str(path), threads=1)  # what `ane train` builds
    assert isinstance(plugin, PositionAnswerer)
    assert (plugin.answer(questions, SceneBatch(frames=frames)) == truth).all()


def test_train_vqa_without_recipe_trains_the_grounded_recipe(
    small_dataset: Path, tmp_path: Path
) -> None:
    from curiosity.cli import main
    from vqa.training.config import RECIPES

    tiny = [*TINY_TRAIN_VQA, "--aux-hidden", "8", "--no-progress"]
    assert (
        main(["train-vqa", "--data", str(small_dataset), "--out", str(tmp_path / "d"), *tiny]) == 0
    )
    config = json.loads((tmp_path / "d" / "config.json").read_text())
    recipe = RECIPES["grounded"]
    assert config["image_head"] == recipe["image_head"] == "keypoints"
    assert config["position_features"] and config["position_detach"] and config["preload"]
    assert config["position_refine"] == 15 and config["fusion"] == "relational"
    assert config["aux_relations"] == 1.0 and config["aux_parse"] == 1.0
    assert config["lr_schedule"] == "cosine" and config["cnn_channels"] == 8
    # --recipe baseline is clevr-iep's CNN+LSTM: the TrainConfig defaults.
    base = [
        "--epochs",
        "1",
        "--threads",
        "1",
        "--cnn-channels",
        "8",
        "--cnn-proj-dim",
        "8",
        "--rnn-dim",
        "16",
        "--wordvec-dim",
        "16",
        "--fc-dims",
        "16",
        "--no-progress",
    ]
    assert (
        main(
            [
                "train-vqa",
                "--data",
                str(small_dataset),
                "--out",
                str(tmp_path / "b"),
                "--recipe",
                "baseline",
                *base,
            ]
        )
        == 0
    )
    config = json.loads((tmp_path / "b" / "config.json").read_text())
    assert config["image_head"] == "flatten" and config["fusion"] == "concat"
    assert config["aux_positions"] == 0.0 and config["lr_schedule"] == "constant"
