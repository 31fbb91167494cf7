"""Real off-screen rendering (EGL): camera orientation, qualities, lazy context."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import curiosity

# red left, blue right, green far (image top), purple near (image bottom), cyan centre.
_SCENE = np.array([[-0.4, 0.2], [0.4, 0.2], [0.0, 0.55], [0.0, -0.15], [0.0, 0.2]])
_MASKS = {
    "red": lambda f: (f[..., 0] > 150) & (f[..., 1] < 80) & (f[..., 2] < 80),
    "blue": lambda f: (f[..., 2] > 150) & (f[..., 0] < 100) & (f[..., 1] < 170),
    "green": lambda f: (f[..., 1] > 150) & (f[..., 0] < 120) & (f[..., 2] < 80),
    "purple": lambda f: (f[..., 0] > 130) & (f[..., 2] > 150) & (f[..., 1] < 100),
    "cyan": lambda f: (f[..., 1] > 150) & (f[..., 2] > 150) & (f[..., 0] < 120),
}


def _centroids(frame: np.ndarray) -> dict[str, tuple[float, float]]:
    out = {}
    for name, mask_fn in _MASKS.items():
        rows, cols = np.nonzero(mask_fn(frame.astype(int)))
        assert rows.size > 5, f"no {name} pixels in the frame"
        out[name] = (rows.mean(), cols.mean())
    return out


@pytest.mark.parametrize("quality", ["fast", "original"])
def test_camera_orientation(quality: str) -> None:
    env = gym.make(curiosity.ENV_ID, render_quality=quality, resolution=64)
    obs, _ = env.reset(options={"object_positions": _SCENE})
    c = _centroids(obs)
    assert c["red"][1] < c["cyan"][1] < c["blue"][1]  # +x is image-right
    assert c["green"][0] < c["cyan"][0] < c["purple"][0]  # +y ("front") is image-up
    env.close()


def test_resolution_and_frame_changes_after_push() -> None:
    env = gym.make(curiosity.ENV_ID, resolution=96)
    obs, _ = env.reset(options={"object_positions": _SCENE})
    assert obs.shape == (96, 96, 3)
    obs2, *_ = env.step(8 * 0 + 0)
    assert np.abs(obs2.astype(int) - obs.astype(int)).sum() > 1000
    env.close()


def test_state_env_creates_no_gl_context_until_rendered() -> None:
    env = gym.make(curiosity.ENV_ID, obs_type="state", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(0)
    assert env.unwrapped._renderer._renderer is None
    frame = env.render()
    assert frame.shape == (64, 64, 3) and frame.dtype == np.uint8
    env.close()


def test_fast_frames_do_not_depend_on_the_framebuffer_size() -> None:
    """'fast' renders in a framebuffer of the observation's size; the frames are those of the
    300x300 framebuffer used before (and by 'original'), MSAA included."""
    from curiosity.env import actions
    from curiosity.env.physics import ClevrPhysics
    from curiosity.env.placement import sample_positions
    from curiosity.env.render import SceneRenderer
    from curiosity.env.scene_xml import SceneOptions

    rng = np.random.default_rng(0)
    worlds = [ClevrPhysics(SceneOptions(offscreen_size=size)) for size in (300, 64)]
    renderers = [SceneRenderer(w.model, 64, "fast") for w in worlds]
    try:
        for _ in range(3):
            start = sample_positions(rng)
            for world in worlds:
                world.reset(start)
            for action in rng.integers(0, 40, 5):
                for world in worlds:
                    actions.execute(world, "perfect", int(action))
                big, small = (r.render(w.data) for r, w in zip(renderers, worlds, strict=True))
                assert np.array_equal(big, small)
    finally:
        for renderer in renderers:
            renderer.close()


def test_a_gl_context_made_elsewhere_first_does_not_crash_training(tmp_path) -> None:
    """A user's own mujoco.Renderer before a pixels env and torch's optimiser: this segfaulted
    (triton loaded after Mesa's LLVM); triton is now kept out of such a process."""
    import subprocess
    import sys

    script = tmp_path / "order.py"
    script.write_text(
        "import os\nos.environ['MUJOCO_GL'] = 'egl'\nimport mujoco\n"
        "m = mujoco.MjModel.from_xml_string(\"<mujoco><worldbody><geom size='1' type='sphere'/>"
        '</worldbody></mujoco>")\n'
        "r = mujoco.Renderer(m, 32, 32)\nr.update_scene(mujoco.MjData(m))\nr.render()\n"
        "import gymnasium as gym, curiosity\n"
        "obs, _ = gym.make('ClevrRobot-v0', obs_type='pixels').reset(seed=0)\n"
        "import torch\n"
        "torch.optim.Adam([torch.nn.Parameter(torch.zeros(2))], fused=True)\n"
        "print('ok', obs.shape)\n"
    )
    result = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, (result.returncode, result.stderr[-2000:])
    assert "ok (64, 64, 3)" in result.stdout


def test_plane_homography_puts_each_sphere_where_it_is_drawn() -> None:
    """The projection of each object's centre lands on the centroid of its pixels in MuJoCo's
    segmentation rendering (within the perspective bias of a sphere's outline, ~0.4 px at 300)."""
    import mujoco

    from curiosity.env.physics import ClevrPhysics
    from curiosity.env.render import SceneRenderer, plane_homography
    from curiosity.world import OBJECT_RADIUS, TABLE_HEIGHT

    physics = ClevrPhysics()
    xy = np.array([[-0.3, 0.2], [0.4, -0.1], [0.0, 0.5], [-0.5, -0.4], [0.3, 0.45]])
    physics.reset(xy)
    size = 300
    renderer = SceneRenderer(physics.model, size)
    renderer.render(physics.data)
    gl = renderer._ensure()
    gl.enable_segmentation_rendering()
    gl.update_scene(physics.data, camera=renderer.camera)
    seg = gl.render()
    gl.disable_segmentation_rendering()
    renderer.close()
    h = plane_homography(physics.model, TABLE_HEIGHT + OBJECT_RADIUS)
    projected = np.c_[xy, np.ones(5)] @ h.T
    uv = (projected[:, :2] / projected[:, 2:] + 1) / 2 * size  # pixels from the top-left corner
    for i in range(5):
        gid = physics.model.geom(f"obj{i}_geom").id
        ys, xs = np.nonzero((seg[..., 0] == gid) & (seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM))
        assert len(xs) > 500, i
        centroid = np.array([xs.mean() + 0.5, ys.mean() + 0.5])
        assert np.abs(uv[i] - centroid).max() < 0.6, (i, uv[i], centroid)
    # +x is image-right and +y image-up (the camera looks along +y)
    assert uv[1, 0] > uv[0, 0] and uv[2, 1] < uv[1, 1]
