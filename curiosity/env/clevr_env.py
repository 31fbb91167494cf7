"""The CLEVR-Robot world as a Gymnasium environment."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from curiosity.env import actions
from curiosity.env.physics import ClevrPhysics
from curiosity.env.placement import sample_positions, validate_positions
from curiosity.env.render import RENDER_QUALITIES, SceneRenderer
from curiosity.env.scene_xml import SceneOptions
from curiosity.env.tasks import GoalTask, Task, make_task
from curiosity.world import (
    NUM_OBJECTS,
    RELATION_MAX_DISTANCE,
    RELATION_MIN_COSINE,
    WALL_X,
    WALL_Y_FAR,
    WALL_Y_NEAR,
)

OBS_TYPES: tuple[str, ...] = ("pixels", "state")
MAX_START_ATTEMPTS = 10_000


def _check_arguments(
    obs_type: str, resolution: int, render_mode: str | None, render_quality: str
) -> None:
    """Refuse an unknown observation type, render mode or quality, or a resolution out of
    range (``ValueError``)."""
    if obs_type not in OBS_TYPES:
        raise ValueError(f"unknown obs_type {obs_type!r}; expected one of {OBS_TYPES}")
    if render_mode not in (None, "rgb_array"):
        raise ValueError(f"unsupported render_mode {render_mode!r}; use None or 'rgb_array'")
    if render_quality not in RENDER_QUALITIES:
        raise ValueError(
            f"unknown render_quality {render_quality!r}; expected one of {RENDER_QUALITIES}"
        )
    if int(resolution) < 8 or int(resolution) > 1024:
        raise ValueError(f"resolution must be between 8 and 1024 pixels, got {resolution}")


def observation_space(obs_type: str, resolution: int) -> spaces.Box:
    """The env's observation space: RGB frames, or the objects' table positions inside the
    walls."""
    if obs_type == "pixels":
        return spaces.Box(0, 255, (resolution, resolution, 3), dtype=np.uint8)
    low = np.tile(np.array([-WALL_X, WALL_Y_NEAR], np.float32), NUM_OBJECTS)
    high = np.tile(np.array([WALL_X, WALL_Y_FAR], np.float32), NUM_OBJECTS)
    return spaces.Box(low, high, dtype=np.float32)


def scene_options(resolution: int, render_quality: str, multisamples: int) -> SceneOptions:
    """The scene's rendering switches for a render quality (shadows, framebuffer size)."""
    # "fast" renders straight at the observation size, so its framebuffer needs no more
    # (the frames are the same as in a 300x300 framebuffer, tested; 7% faster).
    offscreen = resolution if render_quality == "fast" else max(300, resolution)
    shadows = render_quality == "original"
    return SceneOptions(shadows=shadows, offscreen_size=offscreen, multisamples=multisamples)


class ClevrRobotEnv(gym.Env):
    """Five coloured spheres on a table, pushed by a point mass (Jiang et al. 2019).

    ## Description
    A re-implementation of the CLEVR-Robot environment on ``mujoco`` + ``gymnasium`` that keeps
    the original's scene, physics and camera (same start positions and same pushes give the
    same object positions). The model is compiled once; reset writes the state.

    ## Action Space
    ``action_type="perfect"`` (default, the paper's): ``Discrete(40)``, ``a = 8 * object +
    direction`` with objects red, blue, green, purple, cyan and directions +x, +y, -x, -y,
    (+.8,+.8), (-.8,+.8), (+.8,-.8), (-.8,-.8). The agent is teleported 0.15 d behind the object
    and pushes with force d for 40 substeps of 0.01 s. ``"discrete"`` (800-way grid of start
    points) and ``"continuous"`` (``Box(-1, 1.1, (4,))``) are the original's other types.

    ## Observation Space
    ``obs_type="pixels"``: ``Box(0, 255, (resolution, resolution, 3), uint8)`` RGB frames from
    the original's camera (+x image-right, +y image-up). ``obs_type="state"``: ``float32`` vector
    ``[x0, y0, ..., x4, y4]`` of the object centres in the fixed order.

    ## Rewards
    ``task="none"``: 0. ``task="goal"``: ``goal_reward`` (+1) on the step the goal question
    becomes True. ``task="ordering"``: ``ordering_reward`` (+10) on the step the ordering holds.

    ## Starting State
    Five spheres at rest at non-overlapping positions inside the walls, sampled from
    ``np_random``; the agent at the origin. Never a state where the task is already solved.
    ``reset(options={"object_positions": [[x, y]] * 5})`` places them exactly;
    ``options={"goal": text}`` sets the goal of a goal task.

    ## Episode End
    ``terminated`` when the task is solved; ``truncated`` by the ``TimeLimit`` wrapper after
    ``max_episode_steps`` (default 100) when made with ``gymnasium.make``.

    ## Info
    ``is_success``, ``object_positions`` ((5, 3) centres), ``agent_position``, ``goal`` (text).

    ## Arguments
    obs_type: ``"pixels"`` or ``"state"``.
    resolution: Side of the square pixel observation (default 64, as the paper).
    task: ``"none"``, ``"goal"`` or ``"ordering"``.
    goal: Goal text for the goal task (None: sample one per episode from ``goal_family``).
    goal_family: Family of sampled goals (``"one_hop"``, ``"two_hop"``, ``"three_hop"``).
    goal_reward, ordering_reward: Rewards on success.
    ordering_min_cosine, ordering_max_distance: The 'right of' thresholds of the ordering rule.
    ordering_y_spread: Optional bound on max(y) - min(y) for the ordering rule.
    action_type: ``"perfect"``, ``"discrete"`` or ``"continuous"``.
    render_mode: None or ``"rgb_array"``.
    render_quality: ``"fast"`` (direct, no shadows) or ``"original"`` (300x300, shadows, cubic
        resize).
    multisamples: Off-screen anti-aliasing samples.
    top_down: Render from straight above.
    frame_in_info: Also put the rendered frame in ``info["frame"]`` (for a learned answerer
        when the policy observes state).

    Environments pickle (for exact resumption of training): the copy continues the episode
    exactly, with the same random state; the renderer is recreated lazily.

    ## Version History
    v0: initial release.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        obs_type: str = "pixels",
        resolution: int = 64,
        task: str = "none",
        goal: str | None = None,
        goal_family: str = "one_hop",
        goal_reward: float = 1.0,
        ordering_reward: float = 10.0,
        ordering_min_cosine: float = RELATION_MIN_COSINE,
        ordering_max_distance: float = RELATION_MAX_DISTANCE,
        ordering_y_spread: float | None = None,
        action_type: str = "perfect",
        render_mode: str | None = None,
        render_quality: str = "fast",
        multisamples: int = 4,
        top_down: bool = False,
        frame_in_info: bool = False,
    ) -> None:
        self._init_kwargs = {k: v for k, v in locals().items() if k not in ("self", "__class__")}
        _check_arguments(obs_type, resolution, render_mode, render_quality)
        self.obs_type = obs_type
        self.frame_in_info = bool(frame_in_info)
        self.resolution = int(resolution)
        self.action_type = action_type
        self.render_mode = render_mode
        self.action_space = actions.make_action_space(action_type)
        self.task: Task = make_task(
            task,
            goal=goal,
            goal_family=goal_family,
            goal_reward=goal_reward,
            ordering_reward=ordering_reward,
            ordering_min_cosine=ordering_min_cosine,
            ordering_max_distance=ordering_max_distance,
            ordering_y_spread=ordering_y_spread,
        )
        self.observation_space = observation_space(obs_type, self.resolution)
        self.physics = ClevrPhysics(scene_options(self.resolution, render_quality, multisamples))
        self._renderer = SceneRenderer(
            self.physics.model, self.resolution, render_quality, top_down=top_down
        )
        self._positions: NDArray[np.float64] = np.zeros((NUM_OBJECTS, 3))
        self._frame: NDArray[np.uint8] | None = None

    # -- gymnasium API -------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[Any], dict[str, Any]]:
        super().reset(seed=seed)
        options = options or {}
        unknown = set(options) - {"object_positions", "goal"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}")
        if "goal" in options:
            set_goal = getattr(self.task, "set_goal", None)
            if set_goal is None:
                raise ValueError(f"options['goal'] needs task='goal', not {self.task.name!r}")
            set_goal(options["goal"])
        if options.get("object_positions") is not None:
            xy = validate_positions(options["object_positions"])
            self.physics.reset(xy)
            if not self.task.start(self.physics.object_positions(), self.np_random):
                raise ValueError(
                    "the given object_positions already solve the task "
                    f"({self.task.description!r}); an episode never starts solved"
                )
        else:
            self.sample_start()
        self._positions = self.physics.object_positions()
        self._frame = None
        return self._observation(), self._info(False)

    def sample_start(self) -> None:
        """Put the world in a random start state drawn from ``np_random``, never one that
        solves the task (what :meth:`reset` does without options; the task starts its episode).

        Raises:
            RuntimeError: If no unsolved start state is found.
        """
        for _ in range(MAX_START_ATTEMPTS):
            xy = sample_positions(self.np_random)
            self.physics.reset(xy)
            if self.task.start(self.physics.object_positions(), self.np_random):
                return
        raise RuntimeError(
            f"no unsolved start state found in {MAX_START_ATTEMPTS} samples for task "
            f"{self.task.name!r}"
        )

    def step(self, action: Any) -> tuple[NDArray[Any], float, bool, bool, dict[str, Any]]:
        if not self.action_space.contains(action):
            raise ValueError(f"invalid action {action!r} for action space {self.action_space}")
        actions.execute(self.physics, self.action_type, action)
        self._positions = self.physics.object_positions()
        self._frame = None
        outcome = self.task.evaluate(self._positions)
        return (
            self._observation(),
            outcome.reward,
            outcome.success,
            False,
            self._info(outcome.success),
        )

    def render(self) -> NDArray[np.uint8] | None:
        if self.render_mode is None:
            gym.logger.warn(
                'render() called without a render_mode; make the env with render_mode="rgb_array"'
            )
            return None
        return self.frame().copy()

    def close(self) -> None:
        self._renderer.close()

    # -- helpers -------------------------------------------------------------------------------

    def frame(self) -> NDArray[np.uint8]:
        """The current RGB frame at the observation resolution (rendered at most once a step)."""
        if self._frame is None:
            self._frame = self._renderer.render(self.physics.data)
        return self._frame

    @property
    def object_positions(self) -> NDArray[np.float64]:
        """(5, 3) object centres after the last reset or step (a copy)."""
        return self._positions.copy()

    def _observation(self) -> NDArray[Any]:
        if self.obs_type == "pixels":
            return self.frame().copy()
        return self._positions[:, :2].astype(np.float32).reshape(-1)

    def _info(self, success: bool) -> dict[str, Any]:
        info = {
            "is_success": bool(success),
            "object_positions": self._positions.copy(),
            "agent_position": self.physics.agent_position(),
            "goal": self.task.description,
        }
        if self.frame_in_info:
            info["frame"] = self.frame().copy()
        return info

    # -- state ---------------------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue the episode exactly, as JSON-ready values (physics
        state, random generator, the task's goal); the construction arguments are not in it."""
        qpos, qvel = self.physics.get_state()
        rng = self._np_random
        task: dict[str, Any] = {}
        if isinstance(self.task, GoalTask):
            task = {"goal": self.task.description, "candidate": self.task.candidate}
        return {
            "qpos": qpos.tolist(),
            "qvel": qvel.tolist(),
            "rng": None if rng is None else rng.bit_generator.state,
            "rng_seed": getattr(self, "_np_random_seed", None),
            "positions": self._positions.tolist(),
            "task": task,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict`'s output (into an env made with the same arguments).

        Raises:
            ValueError: If the state does not fit this env.
        """
        try:
            qpos = np.asarray(state["qpos"], np.float64)
            qvel = np.asarray(state["qvel"], np.float64)
            positions = np.asarray(state["positions"], np.float64).reshape(NUM_OBJECTS, 3)
            rng_state = state["rng"]
            task = state.get("task") or {}
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(f"not a saved ClevrRobot state: {error}") from None
        if qpos.shape != (self.physics.model.nq,) or qvel.shape != (self.physics.model.nv,):
            raise ValueError("the saved physics state does not fit this scene")
        self.physics.set_state(qpos, qvel)
        if rng_state is not None:
            rng = np.random.Generator(np.random.PCG64())
            rng.bit_generator.state = rng_state
            self._np_random = rng
            self._np_random_seed = state.get("rng_seed")
        if isinstance(self.task, GoalTask) and task.get("goal"):
            if task.get("candidate") is None:
                self.task.set_goal(task["goal"])
            else:
                self.task.set_candidate(int(task["candidate"]))
        self._positions = positions
        self._frame = None

    # -- pickling ------------------------------------------------------------------------------

    def __getstate__(self) -> dict[str, Any]:
        return {"kwargs": self._init_kwargs, **self.state_dict()}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(**state["kwargs"])  # type: ignore[misc]
        self.load_state_dict(state)
