"""The relational answer head (``fusion="relational"``): its structure, its fast paths, and that it
learns the world's relation rule from answers alone."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import torch

from curiosity.lang.relations import relation_tensor
from curiosity.world import ARENA_X, ARENA_Y
from vqa.model import CnnLstm
from vqa.model.relational import HOPS, RelationalHead
from vqa.training.config import TrainConfig

TINY = {
    "image_size": 16,
    "cnn_layers": 2,
    "cnn_channels": 8,
    "image_head": "keypoints",
    "keypoints": 4,
    "coords": True,
    "position_outputs": 10,
    "position_hidden": [16],
    "position_features": True,
    "position_detach": True,
    "fusion": "relational",
    "fc_dims": [16, 16],
    "wordvec_dim": 8,
    "rnn_dim": 8,
}


STEPS = 600


@pytest.fixture(autouse=True)
def one_thread() -> Iterator[None]:
    """These tests run thousands of tiny ops: with every core's OpenMP threads beside any other
    job on the machine they run 20x slower (measured: 53 s against 2.2 s for the relation-loss
    test beside one busy core), so they take one thread."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _model() -> CnnLstm:
    torch.manual_seed(0)
    return CnnLstm(30, **TINY).eval()


def test_logits_are_log_probabilities_and_grid_matches_rows() -> None:
    model = _model()
    images = torch.randint(0, 256, (3, 3, 16, 16), dtype=torch.uint8)
    tokens = torch.randint(1, 30, (5, 7))
    rows = torch.tensor([0, 1, 2, 0, 1])
    with torch.no_grad():
        logits = model(images, tokens, rows)
        features, questions = model.encode_images(images), model.encode_questions(tokens)
        grid = model.classify_grid(features, questions)
    assert logits.shape == (5, 2)
    torch.testing.assert_close(logits.exp().sum(-1), torch.ones(5))
    torch.testing.assert_close(grid[rows, torch.arange(5)], logits)


def test_inference_model_answers_as_the_model() -> None:
    model = _model()
    frames = np.random.default_rng(0).integers(0, 256, (4, 16, 16, 3), dtype=np.uint8)
    tokens = torch.randint(1, 30, (6, 7), generator=torch.Generator().manual_seed(1))
    texts = [f"q{i}" for i in range(6)]
    fast = model.for_inference(frame_cache=8).logits(
        frames, texts, lambda t: tokens[[int(x[1:]) for x in t]]
    )
    with torch.no_grad():
        images = torch.from_numpy(frames).permute(0, 3, 1, 2)
        expected = model.classify_grid(model.encode_images(images), model.encode_questions(tokens))
    torch.testing.assert_close(fast, expected, atol=1e-5, rtol=1e-5)


def test_a_pair_never_relates_to_itself() -> None:
    head = RelationalHead(4, objects=5, hidden=(8,))
    relations = head.image_half(torch.randn(3, 10))
    assert relations.shape == (3, 5, 5, 4)
    assert torch.all(relations[:, torch.arange(5), torch.arange(5)] == 0)


def test_relational_fusion_needs_position_features() -> None:
    with pytest.raises(ValueError, match="needs position_features"):
        CnnLstm(30, **{**TINY, "position_features": False})
    with pytest.raises(ValueError, match="needs position_features"):
        TrainConfig(data="d.h5", out="o", aux_positions=1.0).replace(fusion="relational")
    assert (
        TrainConfig(data="d.h5", out="o").with_recipe("relational").model["fusion"] == "relational"
    )


def test_it_learns_the_relation_rule_and_the_parse_from_answers() -> None:
    """One- and two-hop questions encoded as one-hot (anchor, relation, target) per hop; answers
    from the world's rule on true positions: the head must learn both the parse and the rule."""
    rng = np.random.default_rng(0)
    torch.manual_seed(0)

    def batch(n: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        pos = np.stack([rng.uniform(*ARENA_X, (n, 5)), rng.uniform(*ARENA_Y, (n, 5))], -1)
        rel = relation_tensor(pos)  # (n, 4, 5, 5): "j is r of i"
        hops = rng.integers(1, 3, n)
        chain = np.argsort(rng.random((n, 5)), axis=1)[:, :3]  # distinct colours
        r = rng.integers(0, 4, (n, 2))
        q = np.zeros((n, 2, 14), np.float32)
        answer = np.ones(n, bool)
        for h in range(2):
            used = hops > h
            a, b = chain[:, h], chain[:, h + 1]
            q[used, h, a[used]] = 1
            q[used, h, 5 + r[used, h]] = 1
            q[used, h, 9 + b[used]] = 1
            answer &= ~used | rel[np.arange(n), r[:, h], a, b]
        return (
            torch.from_numpy(q.reshape(n, -1)),
            torch.from_numpy(pos.reshape(n, 10).astype(np.float32)),
            torch.from_numpy(answer.astype(np.int64)),
        )

    head = RelationalHead(28, objects=5, hidden=(32, 32))
    optimizer = torch.optim.Adam(head.parameters(), lr=3e-2)
    schedule = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda step: 1 - step / STEPS)
    rows = torch.arange(512)
    for _ in range(STEPS):
        q, pos, answer = batch(512)
        loss = torch.nn.functional.cross_entropy(head(q, pos, rows), answer)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        schedule.step()
    q, pos, answer = batch(4000)
    with torch.no_grad():
        predicted = head(q, pos, torch.arange(4000)).argmax(-1)
    accuracy = (predicted == answer).float().mean().item()
    majority = max(answer.float().mean().item(), 1 - answer.float().mean().item())
    assert HOPS >= 2
    # a short run (0.953 on this seed): far above always answering the majority (about 0.8)
    assert accuracy > 0.93 and accuracy > majority + 0.08, (accuracy, majority)


def test_the_relation_loss_teaches_the_rule() -> None:
    """``aux_relations``: the pair-relation module, trained only on the rule's labels of true
    positions, answers every ordered pair as the world's rule does on fresh positions."""
    rng = np.random.default_rng(0)
    torch.manual_seed(0)

    def positions(n: int) -> np.ndarray:
        return np.stack([rng.uniform(*ARENA_X, (n, 5)), rng.uniform(*ARENA_Y, (n, 5))], -1)

    head = RelationalHead(8, objects=5, hidden=(32, 32))
    optimizer = torch.optim.Adam(head.relation.parameters(), lr=1e-2)
    before = None
    for _ in range(400):
        pos = torch.from_numpy(positions(256).reshape(256, 10).astype(np.float32))
        loss = head.relation_loss(pos)
        before = float(loss.detach()) if before is None else before
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    pos = positions(2000)
    with torch.no_grad():
        probs = head.image_half(torch.from_numpy(pos.reshape(2000, 10).astype(np.float32)))
    truth = relation_tensor(pos).transpose(0, 2, 3, 1)  # (n, a, b, r): "b is r of a"
    off = ~np.eye(5, dtype=bool)
    accuracy = ((probs.numpy() > 0.5) == truth)[:, off].mean()
    final = float(loss.detach())
    assert final < before / 4 and accuracy > 0.97, (before, final, accuracy)


def test_parse_targets_follow_the_programs_relations() -> None:
    from curiosity.lang import enumerate_questions
    from curiosity.lang.program import relation_triples
    from vqa.model.relational import parse_targets

    for family in ("one_hop", "two_hop", "three_hop"):
        question = enumerate_questions(family)[0]
        key = question.program.key
        targets = parse_targets(key)
        triples = relation_triples(key)
        assert len(triples) == {"one_hop": 1, "two_hop": 2, "three_hop": 2}[family]  # AND of two
        for h, (anchor, relation, target) in enumerate(triples):
            assert tuple(targets[h]) == (
                ["red", "blue", "green", "purple", "cyan"].index(anchor),
                ["left", "right", "front", "behind"].index(relation),
                ["red", "blue", "green", "purple", "cyan"].index(target),
            )
        assert (targets[len(triples) :] == -1).all()


def test_the_parse_loss_teaches_the_parser() -> None:
    torch.manual_seed(0)
    head = RelationalHead(6, objects=5, hidden=(8,))
    q = torch.eye(6)
    targets = torch.full((6, HOPS, 3), -1)
    for i in range(6):
        targets[i, : 1 + i % 3] = torch.tensor([i % 5, i % 4, (i + 1) % 5])
    optimizer = torch.optim.Adam(head.parameters(), lr=0.1)
    first = float(head.parse_loss(q, targets).detach())
    for _ in range(100):
        loss = head.parse_loss(q, targets)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    assert float(loss.detach()) < 0.05 * first
    program = head.question_half(q)
    used = targets[..., 0] >= 0
    assert torch.equal(program[..., -1] > 0.5, used)
    assert torch.equal(program[..., :5].argmax(-1)[used], targets[..., 0][used])


def test_a_relational_run_trains_with_the_parse_loss_and_answers_from_its_checkpoint(
    small_dataset: Path, tmp_path: Path
) -> None:
    from vqa.answerer import VQAAnswerer
    from vqa.training.checkpoint import load_checkpoint
    from vqa.training.train import train

    from .helpers import answer_blank_frames, tiny_config

    config = tiny_config(
        small_dataset,
        tmp_path / "rel",
        image_head="keypoints",
        keypoints=4,
        coords=True,
        aux_positions=1.0,
        position_hidden=(16,),
        position_features=True,
        position_detach=True,
        fusion="relational",
        fc_dims=(16,),
        aux_parse=1.0,
        aux_relations=1.0,
        epochs=1,
    )
    summary = train(config, show_progress=False)
    assert summary["steps"] > 0
    data = load_checkpoint(tmp_path / "rel" / "best.pt")
    assert data["model_kwargs"]["fusion"] == "relational"
    assert data["train_config"]["aux_parse"] == 1.0
    assert data["train_config"]["aux_relations"] == 1.0
    answerer = VQAAnswerer.from_checkpoint(tmp_path / "rel", threads=1)
    answer_blank_frames(
        answerer,
        "Are there any red spheres left of the blue sphere?",
        size=answerer.model.image_size,
    )
    with pytest.raises(ValueError, match="needs fusion relational"):
        TrainConfig(data="d.h5", out="o", aux_parse=1.0)
    with pytest.raises(ValueError, match="needs fusion relational"):
        TrainConfig(data="d.h5", out="o", aux_relations=1.0)
