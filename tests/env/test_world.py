"""The world's facts are written once (curiosity/world.py) and every layer agrees with them."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np

from curiosity import world


def test_the_facts_module_is_pure() -> None:
    tree = ast.parse(Path(world.__file__).read_text())
    imports = [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]
    assert [getattr(n, "module", None) for n in imports] == ["__future__"]  # constants only
    code = (
        "import sys, curiosity.world, curiosity.env.placement, vqa.policies; "
        "print('mujoco' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"  # placement and the dataset policies need no MuJoCo


def test_env_and_language_agree_with_the_facts() -> None:
    from curiosity.env.physics import ClevrPhysics
    from curiosity.env.placement import sample_positions
    from curiosity.env.scene_xml import OBJECT_RGBA
    from curiosity.env.tasks import ORDERING
    from curiosity.lang import relations, scene

    # scene.COLORS is world.OBJECT_COLORS itself: what can differ is what each layer built
    assert tuple(OBJECT_RGBA) == world.OBJECT_COLORS  # the renderer's colours, in order
    assert tuple(o.color for o in scene.DEFAULT_OBJECTS) == world.OBJECT_COLORS
    assert sorted(ORDERING) == sorted(world.OBJECT_COLORS)
    assert all(
        (o.shape, o.size, o.material) == ("sphere", "large", "rubber")
        for o in scene.DEFAULT_OBJECTS
    )
    assert (relations.RELATION_MIN_COSINE, relations.RELATION_MAX_DISTANCE) == (0.6, 0.7)
    physics = ClevrPhysics()
    physics.reset(sample_positions(np.random.default_rng(0)))
    centres = physics.object_positions()  # real MuJoCo: the objects rest on the table
    assert centres.shape == (world.NUM_OBJECTS, 3)
    np.testing.assert_allclose(centres[:, 2], world.OBJECT_Z, atol=1e-9)
    model = physics.model
    rgba = np.array(
        [model.geom_rgba[model.body(f"obj{i}").geomadr[0]] for i in range(world.NUM_OBJECTS)]
    )
    want = np.array([OBJECT_RGBA[c] for c in world.OBJECT_COLORS])
    np.testing.assert_allclose(rgba, want, atol=1e-6)  # obj0..obj4 coloured in the world's order
    assert world.ARENA_X == (-0.47, 0.47) and np.allclose(world.ARENA_Y, (-0.17, 0.57))
