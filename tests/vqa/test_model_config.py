"""The model's config of parts: the flat checkpoint form, validation, and building from it."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from tests.vqa.helpers import TINY_MODEL
from vqa.model import (
    FLAT_NAMES,
    CnnLstm,
    FusionConfig,
    ImageConfig,
    ModelConfig,
    PositionConfig,
    QuestionConfig,
)
from vqa.training.train import TrainConfig

PARTS = {
    "question": QuestionConfig,
    "image": ImageConfig,
    "fusion": FusionConfig,
    "positions": PositionConfig,
}


def test_the_flat_names_name_every_field_of_every_part_once() -> None:
    fields = {(p, f.name) for p, cls in PARTS.items() for f in dataclasses.fields(cls)}
    assert sorted(FLAT_NAMES.values()) == sorted(fields)
    assert [f.name for f in dataclasses.fields(ModelConfig)] == list(PARTS)


def test_flat_kwargs_round_trip_with_plain_types() -> None:
    kwargs = {
        "vocab_size": 30,
        "image_size": 32,
        "cnn_layers": 2,
        "image_head": "keypoints",
        "fusion": "product",
        "position_outputs": 10,
        "position_hidden": (16,),
        "position_features": True,
        "fc_dims": (32, 8),
        "rnn_forget_bias": 1,
    }
    config = ModelConfig.from_kwargs(kwargs)
    assert config.image == ImageConfig(size=32, head="keypoints", layers=2)
    assert config.positions == PositionConfig(outputs=10, hidden=(16,), features=True)
    flat = config.to_kwargs()
    assert list(flat) == list(FLAT_NAMES)  # every argument, in the constructor's order
    assert flat["fc_dims"] == [32, 8] and flat["position_hidden"] == [16]
    assert isinstance(flat["rnn_forget_bias"], float)
    assert all(isinstance(v, (int, float, bool, str, list)) for v in flat.values())
    assert ModelConfig.from_kwargs(flat) == config
    assert CnnLstm(config).kwargs == flat


def test_a_checkpoints_stored_kwargs_give_the_same_model() -> None:
    """Checkpoints store TrainConfig.model_kwargs (every flat argument; older ones a subset,
    with num_answers and rnn_dropout left to their defaults); they load into the same config,
    and the model is built the same way."""
    tiny = TrainConfig(data="x", out="y", model=TINY_MODEL)
    stored = tiny.model_kwargs(47, 64, 5)
    assert list(stored) == list(FLAT_NAMES)
    older = {k: v for k, v in stored.items() if k not in ("num_answers", "rnn_dropout")}
    config = tiny.model_config(47, 64, 5)
    assert config == ModelConfig.from_kwargs(stored) == ModelConfig.from_kwargs(older)
    stored = older
    assert config.fusion.answers == 2 and config.question.rnn_dropout == 0.0
    torch.manual_seed(0)
    flat = CnnLstm(**stored).state_dict()
    torch.manual_seed(0)
    built = CnnLstm.from_config(config).state_dict()
    assert list(flat) == list(built) and all(torch.equal(flat[k], built[k]) for k in flat)


def test_the_parts_check_themselves_with_the_constructors_messages() -> None:
    with pytest.raises(ValueError, match="unknown fusion"):
        FusionConfig(kind="sum")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="not divisible"):
        ImageConfig(size=40)
    with pytest.raises(ValueError, match="keypoint head needs"):
        ImageConfig(head="keypoints", size=33)
    with pytest.raises(ValueError, match="unknown question pooling"):
        QuestionConfig(30, pool="mean")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="position_features needs a position head"):
        PositionConfig(features=True)
    question = QuestionConfig(30)
    with pytest.raises(ValueError, match="keypoint head needs"):
        ModelConfig(question, ImageConfig(head="keypoints"), FusionConfig(kind="film"))
    with pytest.raises(ValueError, match=r"film_layers must be in 1\.\.4, got 5"):
        ModelConfig(question, fusion=FusionConfig(kind="film", film_layers=5))
    with pytest.raises(ValueError, match="position head needs"):
        ModelConfig(question, fusion=FusionConfig(kind="film"), positions=PositionConfig(10))


def test_construction_errors() -> None:
    with pytest.raises(TypeError, match="not both"):
        CnnLstm(ModelConfig(QuestionConfig(30)), fusion="film")
    with pytest.raises(TypeError, match="unknown model arguments: 'bogus'"):
        CnnLstm(30, bogus=1)
    with pytest.raises(TypeError, match="vocab_size"):
        CnnLstm(image_size=32)
    with pytest.raises(TypeError, match="multiple values"):
        CnnLstm(30, vocab_size=30)


def test_the_training_config_restates_no_model_field() -> None:
    """The model's fields are written once, in the parts: the training config holds them by
    their flat names, and each has its flag from the part's field."""
    from vqa.commands.train_vqa import model_flags
    from vqa.model.config import CHOSEN_NAMES, DATA_NAMES, flat_defaults

    assert sorted(CHOSEN_NAMES + DATA_NAMES) == sorted(FLAT_NAMES)
    own = {f.name for f in dataclasses.fields(TrainConfig)}
    assert not own & set(FLAT_NAMES)
    assert TrainConfig(data="x", out="y").model == flat_defaults()
    assert [f.name for f in dataclasses.fields(model_flags())] == list(CHOSEN_NAMES)
    with pytest.raises(ValueError, match="unknown model fields"):
        TrainConfig(data="x", out="y", model={"vocab_size": 3})


def test_the_training_config_and_its_flags_load_no_torch() -> None:
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from vqa.commands.train_vqa import model_flags\n"
        "from vqa.training.config import TrainConfig\n"
        "model_flags()\n"
        "TrainConfig(data='d.h5', out='o').with_recipe('grounded').model_config(40, 64, 5,"
        " camera=(1.0,) * 9)\n"
        "print(sorted(m for m in ('torch', 'mujoco', 'h5py') if m in sys.modules))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.stdout.strip() == "[]", result.stdout + result.stderr
