"""The CNN+LSTM model: shapes, the exactness of its speed-ups, errors, and overfitting."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from torch import nn

from tests.vqa.helpers import TINY_MODEL
from vqa.dataset.torch_data import FrameQADataset, collate_frames
from vqa.model import CnnLstm, count_parameters
from vqa.vocab import language_vocabulary


def _tokens(rows: int, length: int = 12, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    tokens = torch.zeros((rows, length), dtype=torch.long)
    for r in range(rows):
        n = int(torch.randint(3, length + 1, (1,), generator=g))
        tokens[r, 0], tokens[r, n - 1] = 1, 2
        tokens[r, 1 : n - 1] = torch.randint(4, 30, (n - 2,), generator=g)
    return tokens


def test_defaults_are_the_clevr_iep_baseline() -> None:
    model = CnnLstm(len(language_vocabulary()))
    assert model.question.embed.embedding_dim == 300
    assert (model.question.rnn.hidden_size, model.question.rnn.num_layers) == (256, 2)
    assert model.image_dim == 512 * 4 * 4
    assert model.classifier.q_proj.out_features == 1024
    assert model.kwargs["num_answers"] == 2 and model.kwargs["fusion"] == "concat"
    assert all(isinstance(v, (int, float, bool, str, list)) for v in model.kwargs.values())
    assert count_parameters(model) > 10_000_000  # the first FC layer alone is 8.6M


@pytest.mark.parametrize(
    "variant",
    [
        {},
        {"coords": True},
        {"fusion": "film"},
        {"fusion": "film", "film_layers": 2, "coords": True},
        {"fusion": "product"},
        {"image_head": "keypoints", "keypoints": 5},
        {"image_head": "keypoints", "fusion": "product", "coords": True, "position_outputs": 10},
        {
            "image_head": "keypoints",
            "fusion": "product",
            "position_outputs": 10,
            "position_hidden": [16, 16],
            "position_features": True,
        },
        {"question_pool": "max"},
    ],
)
def test_forward_shapes(variant: dict) -> None:
    torch.manual_seed(0)
    model = CnnLstm(30, image_size=32, cnn_layers=3, **{**TINY_MODEL, **variant})
    images = torch.randint(0, 256, (3, 3, 32, 32), dtype=torch.uint8)
    tokens = _tokens(7)
    row_image = torch.tensor([0, 0, 1, 1, 1, 2, 2])
    logits = model(images, tokens, row_image)
    assert logits.shape == (7, 2) and logits.dtype == torch.float32
    logits.sum().backward()  # trainable end to end
    assert model.question.embed.weight.grad is not None


def test_question_state_is_the_last_non_null_token() -> None:
    torch.manual_seed(1)
    model = CnnLstm(30, image_size=16, cnn_layers=2, **TINY_MODEL).eval()
    tokens = _tokens(9, length=14, seed=2)
    tokens[3] = tokens[4]  # a repeated row (encoded once)
    batched = model.encode_questions(tokens)
    for r in range(len(tokens)):
        n = int((tokens[r] != 0).sum())
        out, _ = model.question.rnn(model.question.embed(tokens[r : r + 1, :n]))
        torch.testing.assert_close(batched[r], out[0, -1], rtol=1e-5, atol=1e-6)


def test_split_first_layer_equals_linear_on_the_concatenation() -> None:
    torch.manual_seed(2)
    model = CnnLstm(30, image_size=16, cnn_layers=2, **TINY_MODEL).eval()
    images = torch.randint(0, 256, (2, 3, 16, 16), dtype=torch.uint8)
    tokens, row_image = _tokens(5), torch.tensor([1, 0, 1, 1, 0])
    q = model.encode_questions(tokens)
    image = model.encode_images(images)
    c = model.classifier
    linear = nn.Linear(q.shape[1] + image.shape[1], c.q_proj.out_features)
    with torch.no_grad():
        linear.weight.copy_(torch.cat([c.q_proj.weight, c.image_proj.weight], dim=1))
        linear.bias.copy_(c.q_proj.bias)
    expected = c.rest(linear(torch.cat([q, image[row_image]], dim=1)))
    torch.testing.assert_close(model(images, tokens, row_image), expected, rtol=1e-5, atol=1e-6)


def test_bad_inputs_give_clear_errors() -> None:
    model = CnnLstm(30, image_size=32, cnn_layers=3, **TINY_MODEL)
    with pytest.raises(ValueError, match="trained on 32x32 images, got 64x64"):
        model(torch.zeros((1, 3, 64, 64), dtype=torch.uint8), _tokens(1))
    with pytest.raises(ValueError, match=r"\(batch, 3, H, W\)"):
        model(torch.zeros((1, 32, 32, 3), dtype=torch.uint8), _tokens(1))
    with pytest.raises(ValueError, match="unknown fusion"):
        CnnLstm(30, fusion="sum")
    with pytest.raises(ValueError, match="not divisible"):
        CnnLstm(30, image_size=40)
    with pytest.raises(ValueError, match="unknown image head"):
        CnnLstm(30, image_head="slots")
    with pytest.raises(ValueError, match="keypoint head needs"):
        CnnLstm(30, image_head="keypoints", fusion="film")
    with pytest.raises(ValueError, match="position head needs"):
        CnnLstm(30, fusion="film", position_outputs=10)
    with pytest.raises(ValueError, match="no position head"):
        model.predict_positions(torch.zeros((1, model.image_dim)))
    with pytest.raises(ValueError, match="position_features needs a position head"):
        CnnLstm(30, image_head="keypoints", position_features=True)


def test_position_features_append_the_position_heads_output() -> None:
    torch.manual_seed(5)
    kwargs = {
        **TINY_MODEL,
        "image_head": "keypoints",
        "keypoints": 4,
        "fusion": "product",
        "cnn_layers": 2,
        "position_outputs": 10,
        "position_hidden": [16],
    }
    plain = CnnLstm(30, image_size=16, **kwargs).eval()
    model = CnnLstm(30, image_size=16, **kwargs, position_features=True).eval()
    assert isinstance(model.position_head, nn.Sequential)  # Linear, ReLU, Linear
    assert [m.out_features for m in model.position_head if isinstance(m, nn.Linear)] == [16, 10]
    assert model.image_dim == plain.image_dim + 10 == 3 * 4 + 10
    assert model.classifier.image_proj.in_features == model.image_dim
    images = torch.randint(0, 256, (3, 3, 16, 16), dtype=torch.uint8)
    with torch.no_grad():
        stem = model.stem(model.prepare_images(images))  # the keypoint vector, (3, 12)
        features = model.encode_images(images)
        torch.testing.assert_close(features[:, :12], stem)
        torch.testing.assert_close(features[:, 12:], model.position_head(stem))
        torch.testing.assert_close(model.predict_positions(features), model.position_head(stem))


@pytest.mark.parametrize("detach", [False, True])
def test_position_detach_keeps_the_answer_loss_out_of_the_position_head(detach: bool) -> None:
    torch.manual_seed(6)
    model = CnnLstm(
        30,
        image_size=16,
        **{
            **TINY_MODEL,
            "image_head": "keypoints",
            "keypoints": 4,
            "fusion": "product",
            "cnn_layers": 2,
            "position_outputs": 10,
            "position_hidden": [16],
            "position_features": True,
            "position_detach": detach,
        },
    )
    images = torch.randint(0, 256, (3, 3, 16, 16), dtype=torch.uint8)
    head = list(model.position_head.parameters())
    model(images, _tokens(3)).sum().backward()  # the answer loss alone
    reached = [p.grad is not None and bool(p.grad.abs().sum() > 0) for p in head]
    assert all(reached) != detach
    assert model.stem.heat.weight.grad.abs().sum() > 0  # the stem still learns from answers
    model.zero_grad()
    features = model.encode_images(images)
    model.predict_positions(features).square().sum().backward()  # the auxiliary loss alone
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in head)
    torch.testing.assert_close(model.predict_positions(features), features[:, -10:])


def test_keypoints_are_the_soft_argmax_of_the_heat_maps() -> None:
    torch.manual_seed(3)
    model = CnnLstm(
        30,
        image_size=16,
        cnn_layers=1,
        image_head="keypoints",
        keypoints=3,
        **{**TINY_MODEL, "cnn_proj_dim": 0},
    ).eval()
    stem = model.stem
    images = torch.randint(0, 256, (2, 3, 16, 16), dtype=torch.uint8)
    features = model.encode_images(images)
    assert features.shape == (2, 9)
    maps = stem.heat(stem.convs(model.prepare_images(images)))  # (2, 3, 8, 8)
    ramp = torch.linspace(-1.0, 1.0, 8)
    for b in range(2):
        for k in range(3):
            w = (maps[b, k] * stem.temperature).flatten().softmax(0).view(8, 8)
            x, y = (w.sum(0) * ramp).sum(), (w.sum(1) * ramp).sum()  # columns are x, rows y
            torch.testing.assert_close(features[b, 2 * k], x, rtol=1e-5, atol=1e-6)
            torch.testing.assert_close(features[b, 2 * k + 1], y, rtol=1e-5, atol=1e-6)
            torch.testing.assert_close(features[b, 6 + k], maps[b, k].max())


def test_product_fusion_multiplies_the_projections() -> None:
    torch.manual_seed(4)
    model = CnnLstm(30, image_size=16, cnn_layers=2, fusion="product", **TINY_MODEL).eval()
    images = torch.randint(0, 256, (2, 3, 16, 16), dtype=torch.uint8)
    tokens, row_image = _tokens(4), torch.tensor([1, 0, 0, 1])
    q, image = model.encode_questions(tokens), model.encode_images(images)
    c = model.classifier
    expected = c.rest(c.q_proj(q) * c.image_proj(image)[row_image])
    torch.testing.assert_close(model(images, tokens, row_image), expected, rtol=1e-5, atol=1e-6)


def test_overfits_a_few_hundred_rows(small_dataset: Path) -> None:
    torch.manual_seed(0)
    torch.set_num_threads(1)
    data = FrameQADataset(small_dataset, split="train")
    batch = collate_frames([data[i] for i in range(40)])
    assert 200 <= len(batch["answer"]) <= 400
    model = CnnLstm(
        len(language_vocabulary()),
        cnn_channels=8,
        cnn_proj_dim=16,
        wordvec_dim=32,
        rnn_dim=32,
        fc_dims=(128,),
    )
    optimizer = torch.optim.Adam(model.parameters(), lr=5e-3)
    accuracy = 0.0
    for step in range(300):
        model.train()
        logits = model(batch["image"], batch["tokens"], batch["row_image"])
        loss = nn.functional.cross_entropy(logits, batch["answer"])
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        if step % 20 == 19:
            model.eval()
            with torch.no_grad():
                pred = model(batch["image"], batch["tokens"], batch["row_image"]).argmax(1)
            accuracy = float((pred == batch["answer"]).float().mean())
            if accuracy == 1.0:
                break
    assert accuracy >= 0.99, accuracy


def test_forget_gate_bias_initialisation() -> None:
    model = CnnLstm(30, image_size=16, cnn_layers=2, rnn_forget_bias=2.0, **TINY_MODEL)
    h = TINY_MODEL["rnn_dim"]
    for name, bias in model.question.rnn.named_parameters():
        if name.startswith("bias"):
            assert torch.all(bias[h : 2 * h] == 1.0)  # the gate sees bias_ih + bias_hh = 2
            assert not torch.all(bias[:h] == 1.0)
