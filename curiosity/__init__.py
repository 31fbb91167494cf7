"""Ask & Explore: the CLEVR-Robot world and curiosity-driven agents.

Importing this package registers the Gymnasium environment ``ClevrRobot-v0`` and, unless
``MUJOCO_GL`` is already set, selects EGL for headless rendering (Mesa on a CPU-only machine,
NVIDIA's driver on a GPU machine). MuJoCo itself is imported lazily, when an env is made.
"""

import os

from curiosity.world import EPISODE_STEPS

os.environ.setdefault("MUJOCO_GL", "egl")

from gymnasium.envs.registration import register  # noqa: E402

__version__ = "0.1.0"
ENV_ID = "ClevrRobot-v0"

register(
    id=ENV_ID,
    entry_point="curiosity.env.clevr_env:ClevrRobotEnv",
    max_episode_steps=EPISODE_STEPS,
)

__all__ = ["ENV_ID", "__version__"]
