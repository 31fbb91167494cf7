"""The glimpse refiner: patches where the camera draws each object, a correction that starts
at zero, trained by the position loss alone, and a run that answers from its refined
positions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from curiosity.env.render import object_plane_homography
from tests.vqa.helpers import TINY_MODEL, answer_blank_frames, tiny_config
from vqa.model import CnnLstm
from vqa.model.refine import GlimpseRefiner
from vqa.training.config import TrainConfig

IDENTITY = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]  # table (x, y) = image (u, v)


def test_glimpses_sample_the_frame_around_each_centre_to_a_fraction_of_a_pixel() -> None:
    size = 16
    refiner = GlimpseRefiner(5, objects=2, homography=IDENTITY, image_size=size)
    cols, rows = np.meshgrid(np.arange(size), np.arange(size))
    image = torch.tensor(np.stack([cols, rows, cols * 0]) / size, dtype=torch.float32)[None]
    # centres of pixels (column 3, row 9) and (column 10.25, row 4.5): (i + 0.5) / size * 2 - 1
    centres = torch.tensor([[[3.5, 9.5], [10.75, 5.0]]]) / size * 2 - 1
    patches = refiner.glimpses(image, centres)
    assert patches.shape == (1, 2, 3, 5, 5)
    middle = patches[0, :, :2, 2, 2] * size  # (object, [column, row]) at the patch centre
    torch.testing.assert_close(middle, torch.tensor([[3.0, 9.0], [10.25, 4.5]]))
    # one patch pixel per frame pixel: the column grows by one to the right, the row downwards
    torch.testing.assert_close(patches[0, 0, 0, 2, 3] * size, torch.tensor(4.0))
    torch.testing.assert_close(patches[0, 0, 1, 3, 2] * size, torch.tensor(10.0))
    assert float(refiner.glimpses(image, torch.full((1, 2, 2), 5.0)).abs().max()) == 0.0  # off


def test_an_untrained_refiner_returns_the_coarse_positions() -> None:
    refiner = GlimpseRefiner(7, 5, object_plane_homography().ravel().tolist(), 64)
    positions = torch.rand(3, 10) - 0.5
    torch.testing.assert_close(refiner(torch.rand(3, 5, 64, 64), positions), positions)
    with pytest.raises(ValueError, match="odd"):
        GlimpseRefiner(4, 5, IDENTITY, 64)


def _model() -> CnnLstm:
    torch.manual_seed(0)
    camera = [float(c) for c in object_plane_homography().ravel()]
    return CnnLstm(
        30,
        image_size=16,
        cnn_layers=2,
        image_head="keypoints",
        coords=True,
        position_outputs=10,
        position_hidden=[16],
        position_features=True,
        position_detach=True,
        position_refine=5,
        position_camera=camera,
        **TINY_MODEL,
    )


def test_only_the_position_loss_trains_the_refiner() -> None:
    model = _model()
    torch.nn.init.normal_(model.refiner.mlp[-1].weight, std=0.1)
    images = torch.randint(0, 256, (4, 3, 16, 16), dtype=torch.uint8)
    tokens = torch.randint(4, 30, (4, 6))
    features = model.encode_images(images)
    logits = model.classify(features, model.encode_questions(tokens), torch.arange(4))
    logits.sum().backward(retain_graph=True)

    def untouched(module: torch.nn.Module) -> bool:
        return all(p.grad is None or not p.grad.any() for p in module.parameters())

    assert untouched(model.refiner) and untouched(model.position_head)  # detached for answers
    model.zero_grad(set_to_none=True)
    refined = model.classifier_positions(features)
    coarse = model.predict_positions(features)
    assert not torch.allclose(refined, coarse)
    refined.square().sum().backward()
    assert all(p.grad is not None and p.grad.any() for p in model.refiner.parameters())
    assert untouched(model.position_head)  # the refiner's coarse input is detached
    with pytest.raises(ValueError, match="needs the prepared images"):
        model.readout(features[:, :-10])


def test_refine_options_are_checked() -> None:
    with pytest.raises(ValueError, match="needs position_features"):
        TrainConfig(data="d.h5", out="o", aux_positions=1.0).replace(position_refine=5)
    with pytest.raises(ValueError, match="odd"):
        TrainConfig(data="d.h5", out="o", aux_positions=1.0).replace(
            position_features=True, position_refine=6
        )
    with pytest.raises(ValueError, match="homography"):
        CnnLstm(30, position_outputs=10, position_features=True, position_refine=5)


def test_a_run_with_a_refiner_answers_from_its_refined_positions(
    small_dataset: Path, tmp_path: Path
) -> None:
    from vqa.answerer import PositionAnswerer, VQAAnswerer
    from vqa.training.checkpoint import load_checkpoint
    from vqa.training.train import train

    config = tiny_config(
        small_dataset,
        tmp_path / "refine",
        image_head="keypoints",
        keypoints=4,
        coords=True,
        aux_positions=10.0,
        position_hidden=(16,),
        position_features=True,
        position_detach=True,
        position_refine=5,
        epochs=1,
    )
    assert train(config, show_progress=False)["steps"] > 0
    kwargs = load_checkpoint(tmp_path / "refine" / "best.pt")["model_kwargs"]
    assert kwargs["position_refine"] == 5 and len(kwargs["position_camera"]) == 9
    model = CnnLstm(**kwargs)
    model.load_state_dict(load_checkpoint(tmp_path / "refine" / "best.pt")["state_dict"])
    assert model.refiner is not None and bool(model.refiner.mlp[-1].weight.detach().any())
    # (the correction moved off its zero start)
    for cls in (VQAAnswerer, PositionAnswerer):
        answer_blank_frames(
            cls.from_checkpoint(tmp_path / "refine", threads=1),
            "There is a red sphere; are there any blue spheres left of it?",
        )
