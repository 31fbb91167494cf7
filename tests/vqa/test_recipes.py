"""Recipes: named presets of training fields, applied with dataclasses.replace."""

from __future__ import annotations

import dataclasses

import pytest

from vqa.config import RECIPES, TrainConfig


def test_recipes_name_fields_and_are_read_only() -> None:
    names = {f.name for f in dataclasses.fields(TrainConfig)}
    for recipe in RECIPES.values():
        assert set(recipe) <= names - {"data", "out"}
        with pytest.raises(TypeError):
            recipe["epochs"] = 1  # type: ignore[index]
    assert dict(RECIPES["positions"]) == {
        **RECIPES["keypoints"],
        "aux_hidden": (256, 256),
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
    assert config == TrainConfig(data="d.h5", out="o", seed=4, **RECIPES[name])
    assert dataclasses.replace(config, cnn_channels=8).cnn_channels == 8  # then options win


def test_unknown_recipe() -> None:
    with pytest.raises(ValueError, match="unknown recipe 'fast'"):
        TrainConfig(data="d.h5", out="o").with_recipe("fast")
