"""The learned answerer: the ground-truth answerer's interface, agreement with the model,
question caching, frames from the environment, and clear errors."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from curiosity.lang import Answerer, GroundTruthAnswerer, SceneBatch, parse_question
from tests.vqa.helpers import TINY_MODEL, trained_run
from vqa.answerer import VQAAnswerer
from vqa.model import CnnLstm
from vqa.training.checkpoint import CheckpointError, load_checkpoint, model_from_checkpoint
from vqa.vocab import Vocabulary, VocabularyError, build_vocabulary, language_vocabulary


@pytest.fixture(scope="module")
def run_dir(small_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return trained_run(small_dataset, tmp_path_factory.getbasetemp())


@pytest.fixture(scope="module")
def scenes(small_dataset: Path) -> dict:
    """Frames 0..3 with their positions and the distinct questions asked about them."""
    with h5py.File(small_dataset, "r") as f:
        rows = slice(int(f["frame_rows"][0]), int(f["frame_rows"][4]))
        texts = [f["questions/text"][q].decode() for q in f["qa/question"][rows]]
        return {
            "frames": f["images"][:4],
            "positions": f["positions"][:4],
            "questions": [parse_question(t) for t in dict.fromkeys(texts)],
        }


def test_interface_matches_the_ground_truth(run_dir: Path, scenes: dict) -> None:
    learned = VQAAnswerer.from_checkpoint(run_dir, threads=1)
    truth = GroundTruthAnswerer()
    assert isinstance(learned, Answerer) and learned.requires == frozenset({"frames"})
    both = SceneBatch(positions=scenes["positions"], frames=scenes["frames"])
    questions = scenes["questions"]
    for answerer in (learned, truth):  # interchangeable for a caller that fills both fields
        out = answerer.answer(questions, both)
        assert out.shape == (4, len(questions)) and out.dtype == np.bool_
        assert answerer.answer([], both).shape == (4, 0)
    single = learned.answer(questions, SceneBatch(frames=scenes["frames"][0]))
    assert single.shape == (1, len(questions))
    assert (single[0] == learned.answer(questions, both)[0]).all()
    probs = learned.probabilities(questions, both)
    assert (
        probs.shape == (4, len(questions))
        and ((probs > 0.5) == learned.answer(questions, both)).all()
    )


def test_agrees_with_the_model(run_dir: Path, scenes: dict) -> None:
    data = load_checkpoint(run_dir / "best.pt")
    model = model_from_checkpoint(data)
    vocab = Vocabulary.from_json(data["vocab"])
    questions = scenes["questions"]
    logits = VQAAnswerer(model, vocab).logits(questions, SceneBatch(frames=scenes["frames"]))
    tokens = torch.from_numpy(vocab.encode_many([q.text for q in questions]).astype(np.int64))
    images = torch.from_numpy(scenes["frames"]).permute(0, 3, 1, 2)
    with torch.no_grad():
        for b in range(4):
            expected = model(
                images[b : b + 1], tokens, torch.zeros(len(questions), dtype=torch.long)
            )
            torch.testing.assert_close(logits[b], expected, rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize(
    "variant",
    [
        {"coords": True},
        {"fusion": "film"},
        {"fusion": "film", "film_layers": 4, "coords": True},
        {"fusion": "product"},
        {
            "image_head": "keypoints",
            "cnn_layers": 2,
            "coords": True,
            "fusion": "product",
            "position_outputs": 10,
        },
        {
            "image_head": "keypoints",
            "cnn_layers": 2,
            "coords": True,
            "fusion": "product",
            "position_outputs": 10,
            "position_hidden": [16],
            "position_features": True,
        },
    ],
)
def test_variants_and_folded_batchnorm_agree(variant: dict, scenes: dict) -> None:
    torch.manual_seed(0)
    vocab = language_vocabulary()
    model = CnnLstm(len(vocab), **{**TINY_MODEL, **variant})
    for module in model.modules():  # non-trivial BatchNorm statistics to fold
        if isinstance(module, torch.nn.BatchNorm2d):
            module.running_mean.uniform_(-0.5, 0.5)
            module.running_var.uniform_(0.5, 2.0)
    model.eval()
    questions = scenes["questions"][:3]
    answerer = VQAAnswerer(model, vocab)
    logits = answerer.logits(questions, SceneBatch(frames=scenes["frames"]))
    tokens = torch.from_numpy(vocab.encode_many([q.text for q in questions]).astype(np.int64))
    images = torch.from_numpy(scenes["frames"]).permute(0, 3, 1, 2)
    with torch.no_grad():
        expected = model(images.repeat_interleave(3, 0), tokens.repeat(4, 1))
    torch.testing.assert_close(logits.reshape(12, 2), expected, rtol=1e-4, atol=1e-4)
    fast = VQAAnswerer(model, vocab, dtype="bfloat16").logits(
        questions, SceneBatch(frames=scenes["frames"])
    )
    assert fast.shape == logits.shape and fast.dtype == torch.float32


def test_question_cache(run_dir: Path, scenes: dict) -> None:
    answerer = VQAAnswerer.from_checkpoint(run_dir, cache_size=3)
    calls = []
    model = answerer.inference.model  # the copy the answers come from
    encode = model.encode_questions
    model.encode_questions = lambda tokens: calls.append(len(tokens)) or encode(tokens)
    questions = scenes["questions"][:3]
    batch = SceneBatch(frames=scenes["frames"])
    first = answerer.answer(questions, batch)
    assert answerer.cache_info() == (0, 3, 3, 3)
    second = answerer.answer(questions, SceneBatch(frames=scenes["frames"][::-1].copy()))
    assert (second == first[::-1]).all()
    assert calls == [3] and answerer.cache_info().hits == 3  # encoded once
    answerer.answer(scenes["questions"][3:5], batch)  # evicts the two least recent
    assert answerer.cache_info().size == 3 and calls == [3, 2]
    answerer.answer(questions[2:3], batch)
    assert calls == [3, 2]  # still cached
    answerer.clear_cache()
    assert answerer.cache_info().size == 0


def test_frames_straight_from_the_environment(run_dir: Path) -> None:
    from curiosity.env.clevr_env import ClevrRobotEnv

    env = ClevrRobotEnv(obs_type="pixels", resolution=64)
    try:
        obs, _ = env.reset(seed=0)
        frames = [obs]
        for action in (3, 17):
            frames.append(env.step(action)[0])
    finally:
        env.close()
    question = parse_question("There is a red sphere; are there any blue spheres left of it?")
    answerer = VQAAnswerer.from_checkpoint(run_dir)
    out = answerer.answer([question], SceneBatch(frames=np.stack(frames)))
    assert out.shape == (3, 1) and out.dtype == np.bool_
    assert out[0, 0] == answerer.answer([question], SceneBatch(frames=frames[0]))[0, 0]


def test_vocabulary_errors_name_the_words(run_dir: Path, tmp_path: Path) -> None:
    answerer = VQAAnswerer.from_checkpoint(run_dir)
    with pytest.raises(VocabularyError, match="'glowing', 'pyramids'"):
        answerer.check_questions(["Are there any glowing pyramids left of the red sphere?"])
    answerer.check_questions(
        [parse_question("There is a red sphere; are there any blue spheres left of it?")]
    )
    words = [t for t in language_vocabulary().token_to_idx if t != "purple" and "<" not in t]
    small = build_vocabulary(words)
    answerer = VQAAnswerer(CnnLstm(len(small), **TINY_MODEL), small)
    with pytest.raises(VocabularyError, match="'purple'"):
        answerer.answer(
            [parse_question("There is a red sphere; are there any purple spheres behind it?")],
            SceneBatch(frames=np.zeros((1, 64, 64, 3), np.uint8)),
        )
    with pytest.raises(ValueError, match="vocabulary has"):
        VQAAnswerer(CnnLstm(len(small) + 1, **TINY_MODEL), small)


def test_bad_frames_and_paths(run_dir: Path, tmp_path: Path) -> None:
    answerer = VQAAnswerer.from_checkpoint(run_dir)
    question = [parse_question("There is a blue sphere; are there any red spheres left of it?")]
    with pytest.raises(ValueError, match="trained on 64x64 frames, got 32x32"):
        answerer.answer(question, SceneBatch(frames=np.zeros((2, 32, 32, 3), np.uint8)))
    with pytest.raises(ValueError, match="uint8"):
        answerer.answer(question, SceneBatch(frames=np.zeros((2, 64, 64, 3), np.float32)))
    with pytest.raises(ValueError, match=r"\(B, H, W, 3\)"):
        answerer.answer(question, SceneBatch(frames=np.zeros((2, 3, 64, 64), np.uint8)))
    with pytest.raises(ValueError, match="needs scenes.frames"):
        answerer.answer(question, SceneBatch(positions=np.zeros((1, 5, 3))))
    with pytest.raises(CheckpointError, match="no such checkpoint"):
        VQAAnswerer.from_checkpoint(tmp_path / "missing.pt")
    with pytest.raises(CheckpointError, match="without best.pt"):
        VQAAnswerer.from_checkpoint(tmp_path)
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint" * 10)
    with pytest.raises(CheckpointError, match="not a readable VQA checkpoint"):
        VQAAnswerer.from_checkpoint(junk)
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(2)}, foreign)
    with pytest.raises(CheckpointError, match="not an Ask & Explore VQA checkpoint"):
        VQAAnswerer.from_checkpoint(foreign)
    future = tmp_path / "future.pt"
    torch.save({**torch.load(run_dir / "best.pt", weights_only=True), "format_version": 99}, future)
    with pytest.raises(CheckpointError, match="format_version 99"):
        VQAAnswerer.from_checkpoint(future)


def test_frame_cache_same_answers_each_frame_encoded_once(run_dir: Path, scenes: dict) -> None:
    """With a frame cache the image branch sees each frame once; answers do not change."""
    plain = VQAAnswerer.from_checkpoint(run_dir, threads=1)
    cached = VQAAnswerer.from_checkpoint(run_dir, threads=1, frame_cache=3)
    seen: list[int] = []
    cached.inference.model.stem.register_forward_hook(lambda _, x, __: seen.append(len(x[0])))
    questions = scenes["questions"]
    frames = scenes["frames"]
    for batch in (frames[[0, 1, 0]], frames[[1, 2]], frames[[2, 3, 1]], frames[[0]]):
        scene = SceneBatch(frames=batch)
        assert np.array_equal(cached.answer(questions, scene), plain.answer(questions, scene))
    # new frames only: [0, 1], then [2], then [3] (1 and 2 cached), then 0 again (evicted)
    assert seen == [2, 1, 1, 1]
    with pytest.raises(ValueError, match="frame_cache"):
        VQAAnswerer.from_checkpoint(run_dir, frame_cache=-1)


def test_bench_times_a_given_checkpoint(run_dir: Path) -> None:
    """``ane bench --suite vqa --vqa CKPT`` times the trained model (it used to fail)."""
    import subprocess
    import sys

    from vqa.bench import latency

    figures = latency({}, repeats=3, batches=(1,), checkpoint=str(run_dir))
    assert figures["B1_n8_ms"] > 0
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "curiosity.cli",
            "bench",
            "--suite",
            "vqa",
            "--vqa",
            str(run_dir / "missing.pt"),
            "--quick",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and "checkpoint" in bad.stderr
