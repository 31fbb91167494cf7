"""The model's one inference path: a frozen folded copy that computes B frames x Q questions
through the model's own methods, with its caches."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from curiosity.env.render import object_plane_homography
from tests.vqa.helpers import TINY_MODEL
from vqa.model import CnnLstm, InferenceModel

VARIANTS = [
    {},
    {"fusion": "film", "film_layers": 2, "coords": True},
    {"fusion": "product", "classifier_dropout": 0.2},
    {
        "image_head": "keypoints",
        "fusion": "product",
        "coords": True,
        "position_outputs": 10,
        "position_hidden": [16],
        "position_features": True,
        "position_detach": True,
    },
    {  # a glimpse refiner on the predicted positions (the real camera's homography)
        "image_head": "keypoints",
        "coords": True,
        "position_outputs": 10,
        "position_hidden": [16],
        "position_features": True,
        "position_detach": True,
        "position_refine": 5,
        "position_camera": [float(c) for c in object_plane_homography().ravel()],
    },
]


def _model(variant: dict) -> CnnLstm:
    torch.manual_seed(0)
    model = CnnLstm(30, image_size=16, cnn_layers=2, **{**TINY_MODEL, **variant})
    if model.refiner is not None:  # a correction that is not zero, to be computed the same
        torch.nn.init.normal_(model.refiner.mlp[-1].weight, std=0.1)
    for module in model.modules():  # non-trivial BatchNorm statistics to fold
        if isinstance(module, torch.nn.BatchNorm2d):
            module.running_mean.uniform_(-0.5, 0.5)
            module.running_var.uniform_(0.5, 2.0)
    return model


def _tokens(rows: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(1)
    tokens = torch.zeros((rows, 8), dtype=torch.long)
    tokens[:, 0], tokens[:, 7] = 1, 2
    tokens[:, 1:7] = torch.randint(4, 30, (rows, 6), generator=g)
    return tokens


@pytest.mark.parametrize("variant", VARIANTS)
def test_classify_grid_is_every_question_on_every_frame(variant: dict) -> None:
    model = _model(variant).eval()
    images = torch.randint(0, 256, (3, 3, 16, 16), dtype=torch.uint8)
    tokens = _tokens(4)
    with torch.no_grad():
        grid = model.classify_grid(model.encode_images(images), model.encode_questions(tokens))
        rows = model(images.repeat_interleave(4, 0), tokens.repeat(3, 1))
    torch.testing.assert_close(grid.reshape(12, 2), rows, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("variant", VARIANTS)
def test_for_inference_is_a_frozen_copy_that_agrees_with_the_model(variant: dict) -> None:
    model = _model(variant)  # in training mode: the copy is in eval mode, the model untouched
    before = {k: v.clone() for k, v in model.state_dict().items()}
    inference = model.for_inference(frame_cache=2)
    assert isinstance(inference, InferenceModel) and model.training
    assert all(torch.equal(before[k], v) for k, v in model.state_dict().items())
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in inference.model.stem.modules())
    frames = np.random.default_rng(0).integers(0, 256, (3, 16, 16, 3), dtype=np.uint8)
    tokens = _tokens(4)
    texts = [f"q{i}" for i in range(4)]
    logits = inference.logits(frames, texts, lambda missing: tokens[[int(t[1]) for t in missing]])
    model.eval()
    images = torch.from_numpy(frames).permute(0, 3, 1, 2)
    with torch.no_grad():
        expected = model(images.repeat_interleave(4, 0), tokens.repeat(3, 1))
    assert logits.shape == (3, 4, 2) and logits.dtype == torch.float32
    torch.testing.assert_close(logits.reshape(12, 2), expected, rtol=1e-4, atol=1e-4)
    assert inference.cache_info() == (0, 4, 4, 4096)
    assert inference.logits(frames, [], lambda missing: tokens).shape == (3, 0, 2)
    if model.position_head is not None:
        with torch.no_grad():
            positions = model.classifier_positions(model.encode_images(images))
        torch.testing.assert_close(inference.positions(frames), positions, rtol=1e-4, atol=1e-4)


def test_the_frame_cache_keeps_features_by_content() -> None:
    inference = _model({}).for_inference(frame_cache=2)
    seen: list[int] = []
    inference.model.stem.register_forward_hook(lambda _, x, __: seen.append(len(x[0])))
    frames = np.random.default_rng(1).integers(0, 256, (3, 16, 16, 3), dtype=np.uint8)
    first = inference.frame_features(frames[[0, 1, 0]])
    again = inference.frame_features(frames[[1, 2]])  # 1 cached; 2 new evicts 0
    inference.frame_features(frames[[0]])
    assert seen == [2, 1, 1]
    assert torch.equal(first[0], first[2]) and torch.equal(first[1], again[0])
    with pytest.raises(ValueError, match="dtype must be one of"):
        _model({}).for_inference(dtype="float16")
