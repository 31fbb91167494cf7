"""Recipes: named presets of training and model fields, applied with TrainConfig.replace."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from vqa.training.config import RECIPES, TrainConfig


def test_recipes_name_fields_and_are_read_only() -> None:
    names = set(TrainConfig(data="d.h5", out="o").to_dict())
    for recipe in RECIPES.values():
        assert set(recipe) <= names - {"data", "out"}
        with pytest.raises(TypeError):
            recipe["epochs"] = 1  # type: ignore[index]
    assert dict(RECIPES["positions"]) == {
        **RECIPES["keypoints"],
        "position_hidden": (256, 256),
        "position_features": True,
        "position_detach": True,
        "epochs": 7,
    }
    assert dict(RECIPES["refined"]) == {**RECIPES["positions"], "position_refine": 15}
    assert dict(RECIPES["grounded"]) == {
        **RECIPES["relational"],
        "position_refine": 15,
        "aux_relations": 1.0,
        "epochs": 5,
    }


@pytest.mark.parametrize("name", list(RECIPES))
def test_with_recipe_replaces_the_recipes_fields(name: str) -> None:
    base = TrainConfig(data="d.h5", out="o", seed=4)
    config = base.with_recipe(name)
    assert config == TrainConfig.from_dict({"data": "d.h5", "out": "o", "seed": 4, **RECIPES[name]})
    assert config.replace(cnn_channels=8).model["cnn_channels"] == 8  # then options win


def test_unknown_recipe() -> None:
    with pytest.raises(ValueError, match="unknown recipe 'fast'"):
        TrainConfig(data="d.h5", out="o").with_recipe("fast")


RESOLVED = Path(__file__).with_name("recipes_resolved.json")
"""Every recipe's resolved configuration: its ``TrainConfig`` (the recipe over the defaults)
and the model that config builds (:meth:`TrainConfig.model_config`, every part's field, for a
vocabulary of 40 words, 64-pixel frames and 5 objects; the camera homography by its length).
A recipe's result changes with any of these, so a change here is a behaviour change: measure
the recipe again (docs/vqa_model.md) and then update this file by hand."""


def _resolved(name: str) -> dict[str, Any]:
    config = TrainConfig(data="d.h5", out="o").with_recipe(name)
    train = {k: v for k, v in config.to_dict().items() if k not in ("data", "out")}
    model = config.model_config(vocab_size=40, image_size=64, objects=5).to_kwargs()
    model["position_camera"] = len(model["position_camera"])
    resolved: dict[str, Any] = json.loads(json.dumps({"train_config": train, "model": model}))
    return resolved


def test_every_recipe_is_pinned() -> None:
    assert set(json.loads(RESOLVED.read_text())) == set(RECIPES)


@pytest.mark.parametrize("name", list(RECIPES))
def test_a_recipes_resolved_configuration_is_pinned(name: str) -> None:
    pinned = json.loads(RESOLVED.read_text())[name]
    now = _resolved(name)
    for part in ("train_config", "model"):
        changed = {
            key: (pinned[part].get(key, "<absent>"), now[part].get(key, "<absent>"))
            for key in sorted(set(pinned[part]) | set(now[part]))
            if pinned[part].get(key, "<absent>") != now[part].get(key, "<absent>")
        }
        assert not changed, f"recipe {name}: {part} changed (pinned, now): {changed}"
