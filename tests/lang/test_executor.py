"""Semantics of the reference interpreter on hand-built scenes."""

from __future__ import annotations

import numpy as np
import pytest

from curiosity.lang import (
    DEFAULT_OBJECTS,
    Node,
    ObjectAttributes,
    Program,
    Scene,
    execute,
    parse_question,
)

RED, BLUE, GREEN, PURPLE, CYAN = range(5)


def far_scene(**placed: tuple[float, float]) -> Scene:
    """Every object far from every other (no relation holds) except those placed."""
    positions = np.array([[4.0 * k, 9.0] for k in range(5)])
    names = ["red", "blue", "green", "purple", "cyan"]
    for name, xy in placed.items():
        positions[names.index(name)] = xy
    return Scene(positions)


def ask(text: str, scene: Scene) -> bool:
    return execute(parse_question(text).program, scene)


def test_scene_validation() -> None:
    with pytest.raises(ValueError, match="shape"):
        Scene(np.zeros((5, 4)))
    with pytest.raises(ValueError, match="finite"):
        Scene(np.full((5, 2), np.nan))
    with pytest.raises(ValueError, match="5 positions but 4"):
        Scene(np.zeros((5, 2)), DEFAULT_OBJECTS[:4])
    scene = Scene([[0, 0], [1, 1], [2, 2], [3, 3], [4, 4]])
    assert scene.positions.dtype == np.float64 and not scene.positions.flags.writeable
    assert scene.num_objects == 5
    assert [o.color for o in DEFAULT_OBJECTS] == ["red", "blue", "green", "purple", "cyan"]
    assert all(
        o.shape == "sphere" and o.material == "rubber" and o.size == "large"
        for o in DEFAULT_OBJECTS
    )


def test_zero_hop_is_always_true_in_the_default_world() -> None:
    scene = far_scene()
    assert ask("Are there any red spheres?", scene)
    assert ask("Is there a cyan rubber ball?", scene)
    assert ask("Are there any green things?", scene)
    assert not ask("Is there a red metal sphere?", scene)
    assert not ask("Are there any blue cubes?", scene)


def test_one_hop() -> None:
    scene = far_scene(red=(0.0, 0.0), blue=(-0.4, 0.0), green=(0.0, 0.5), purple=(0.1, -0.5))
    assert ask("There is a red sphere; are there any blue spheres left of it?", scene)
    assert not ask("There is a red sphere; are there any blue spheres right of it?", scene)
    assert ask("There is a blue sphere; are there any red spheres to the right of it?", scene)
    assert ask("There is a red ball, are there any green balls in front of it?", scene)
    assert ask("There is a red ball; are there any purple matte balls behind it?", scene)
    assert not ask("There is a red ball; are there any cyan balls behind it?", scene)
    # The dangling exist and the materials do not change anything ...
    assert ask("There is a red rubber sphere; are there any blue rubber spheres left it?", scene)
    # ... but an impossible material empties the set.
    assert not ask("There is a red metal sphere; are there any blue spheres left of it?", scene)
    # Too far: the green one is 0.5 in front of red, purple 0.5 behind; green-purple is 1.0 away.
    assert not ask("There is a purple sphere; are there any green spheres in front of it?", scene)


QUESTION_2HOP = (
    "Are there any green spheres that are left of the blue sphere that is behind the red sphere?"
)


def test_two_hop_middle_holds() -> None:
    scene = far_scene(red=(0.0, 0.0), blue=(0.0, -0.4), green=(-0.4, -0.4))
    assert ask(QUESTION_2HOP, scene)


def test_two_hop_middle_fails_means_false() -> None:
    # Green is left of blue, but blue is not behind red: existential semantics give False.
    scene = far_scene(red=(0.0, 0.0), blue=(0.3, 0.3), green=(-0.1, 0.3))
    assert ask("There is a blue sphere; are there any green spheres left of it?", scene)
    assert not ask("There is a red sphere; are there any blue spheres behind it?", scene)
    assert not ask(QUESTION_2HOP, scene)


def test_two_hop_last_hop_fails() -> None:
    scene = far_scene(red=(0.0, 0.0), blue=(0.0, -0.4), green=(0.4, -0.4))
    assert not ask(QUESTION_2HOP, scene)


QUESTION_3HOP = (
    "There is a green sphere behind the red sphere; are there any blue spheres in "
    "front of the purple sphere?"
)


def test_three_hop() -> None:
    both = far_scene(red=(0.0, 0.0), green=(0.0, -0.4), purple=(2.0, 0.0), blue=(2.0, 0.4))
    assert ask(QUESTION_3HOP, both)
    premise_false = far_scene(red=(0.0, 0.0), green=(0.0, 0.4), purple=(2.0, 0.0), blue=(2.0, 0.4))
    assert ask(
        "There is a purple sphere; are there any blue spheres in front of it?", premise_false
    )
    assert not ask(QUESTION_3HOP, premise_false)
    second_false = far_scene(red=(0.0, 0.0), green=(0.0, -0.4), purple=(2.0, 0.0), blue=(2.0, -0.4))
    assert not ask(QUESTION_3HOP, second_false)


def test_relate_is_existential_over_its_input_set() -> None:
    # relate on {red, blue}: things right of red OR right of blue.
    program = Program(
        (
            Node("scene"),
            Node("filter_color", (0,), ("red",)),
            Node("scene"),
            Node("filter_color", (2,), ("blue",)),
            Node("union", (1, 3)),
            Node("relate", (4,), ("right",)),
            Node("filter_color", (5,), ("green",)),
            Node("exist", (6,)),
        )
    )
    assert execute(program, far_scene(blue=(0.0, 0.0), green=(0.4, 0.0)))
    assert execute(program, far_scene(red=(0.0, 0.0), green=(0.4, 0.0)))
    assert not execute(program, far_scene(red=(0.0, 0.0), green=(-0.4, 0.0)))


def test_intersect_and_size_filter_and_other_attribute_tables() -> None:
    objects = (
        ObjectAttributes("red", shape="cube", material="metal", size="small"),
        ObjectAttributes("red", shape="sphere"),
        ObjectAttributes("blue", shape="cylinder"),
    )
    scene = Scene(np.array([[0.0, 0.0], [5.0, 5.0], [0.4, 0.0]]), objects)
    small_red = Program(
        (
            Node("scene"),
            Node("filter_size", (0,), ("small",)),
            Node("scene"),
            Node("filter_color", (2,), ("red",)),
            Node("intersect", (1, 3)),
            Node("relate", (4,), ("right",)),
            Node("filter_shape", (5,), ("cylinder",)),
            Node("exist", (6,)),
        )
    )
    assert execute(small_red, scene)
    assert not execute(
        parse_question(
            "There is a red rubber sphere; are there any blue things right of it?"
        ).program,
        scene,
    )
    assert execute(
        parse_question(
            "There is a red shiny block; are there any blue objects right of it?"
        ).program,
        scene,
    )


def test_and_node_and_thresholds_keywords() -> None:
    scene = far_scene(red=(0.0, 0.0), blue=(0.65, 0.0))
    program = parse_question("There is a red sphere; are there any blue spheres right of it?")
    assert execute(program.program, scene)
    assert not execute(program.program, scene, max_distance=0.6)
