"""The CLEVR-Robot world: scene, physics, rendering, actions, tasks and the Gymnasium env.

``ClevrRobotEnv`` is imported on first access, so the physics modules can be used alone.
"""

from __future__ import annotations

from typing import Any

__all__ = ["ClevrRobotEnv"]


def __getattr__(name: str) -> Any:
    if name == "ClevrRobotEnv":
        from curiosity.env.clevr_env import ClevrRobotEnv

        return ClevrRobotEnv
    raise AttributeError(f"module 'curiosity.env' has no attribute {name!r}")
