"""Look, don't only read: a trained policy's episodes as an animated GIF with captions.

Each frame shows the scene after a push, rendered at a display resolution of its own (the
policy still sees its own observations), and beside it the episode's goal, the step, the return
so far, and the questions the run's Ask & Explore schedule asks at that step with their
ground-truth answers before and after the push; a flipped answer is drawn in red. The questions
come from the run's final schedule (``questions.json``): its rows are asked in the order that
training would ask them. Methods without questions show the goal only.
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numpy.typing import NDArray

from curiosity.errors import InputError, NoSuchFileError
from curiosity.training import rundir

if TYPE_CHECKING:
    from stable_baselines3.common.vec_env import DummyVecEnv

    from curiosity.lang import Question
    from curiosity.rewards.questions import QuestionSchedule
    from curiosity.training.config import TrainConfig
    from curiosity.training.policy import TrainedPolicy

PANEL_WIDTH = 420
"""Width of the caption panel beside each frame, in pixels."""


def _font(size: int) -> Any:
    import matplotlib
    from PIL import ImageFont

    path = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
    return ImageFont.truetype(str(path), size)


def describe_action(action: int) -> str:
    """``push red right`` for a perfect action (object colour, push direction)."""
    from curiosity.env.actions import DIRECTION_NAMES, decode_perfect
    from curiosity.world import OBJECT_COLORS

    obj, direction = decode_perfect(action)
    return f"{OBJECT_COLORS[obj]} {DIRECTION_NAMES[direction]}"


def compose(frame: NDArray[np.uint8], lines: list[tuple[str, str]]) -> Any:
    """One GIF frame: the scene and a caption panel of ``(text, colour)`` lines."""
    from PIL import Image, ImageDraw

    size = frame.shape[0]
    image = Image.new("RGB", (size + PANEL_WIDTH, size), "white")
    image.paste(Image.fromarray(frame), (0, 0))
    draw = ImageDraw.Draw(image)
    font = _font(max(10, size // 20))
    y = 6
    for text, colour in lines:
        for part in textwrap.wrap(text, width=max(20, PANEL_WIDTH // 8)) or [""]:
            draw.text((size + 8, y), part, fill=colour, font=font)
            y += font.size + 3
    return image


def record_video(
    run_dir: str | Path,
    path: str | Path,
    *,
    episodes: int = 2,
    seed: int | None = None,
    deterministic: bool = False,
    size: int = 256,
    fps: float = 4.0,
) -> dict[str, Any]:
    """Play ``episodes`` episodes of the run's policy and save them as a GIF.

    Args:
        run_dir: A run directory with ``config.json`` and ``policy.zip``.
        path: The ``.gif`` to write (atomically).
        episodes: Episodes to record.
        seed: Seed of the episodes (default: the run's seed + 10_000, as ``ane evaluate``).
        deterministic: Argmax actions.
        size: Display resolution of the scene.
        fps: Frames per second of the GIF.

    Returns:
        What was recorded (episodes, frames, successes, path).

    Raises:
        ValueError: Not a ``.gif`` path, or a bad size.
        FileNotFoundError: Not a run directory, or no saved policy.
    """
    from curiosity.io import atomic_output
    from curiosity.training.policy import TrainedPolicy, read_run_config

    run_dir, path = Path(run_dir), Path(path)
    _check_output(path, size)
    config = read_run_config(run_dir)
    schedule = _final_schedule(config, run_dir)
    trained = TrainedPolicy(run_dir, seed)
    display = Display(size)
    header = f"{config.method} on {config.task}" + (
        f" (rung {config.rung})" if config.task == "ordering" else ""
    )
    try:
        images, successes = _play(trained, schedule, display, header, episodes, deterministic)
    finally:
        trained.venv.close()
        display.close()
    duration = int(round(1000 / fps))
    with atomic_output(path) as tmp:
        images[0].save(
            tmp, format="GIF", save_all=True, append_images=images[1:], duration=duration, loop=0
        )
    return {
        "video": str(path),
        "episodes": episodes,
        "frames": len(images),
        "successes": int(sum(successes)),
        "seed": trained.seed,
    }


def _check_output(path: Path, size: int) -> None:
    """Refuse a video that is not a GIF, a size out of range or a missing directory."""
    if path.suffix.lower() != ".gif":
        raise InputError(f"--video {path}: only animated GIFs (.gif) are written")
    if not 64 <= size <= 1024:
        raise InputError(f"the video size must be between 64 and 1024 pixels, got {size}")
    if not path.parent.is_dir():
        raise NoSuchFileError(f"--video: directory {path.parent} does not exist")


def _final_schedule(config: TrainConfig, run_dir: Path) -> QuestionSchedule | None:
    """The run's final question schedule, asking one env's questions (None: a run without
    questions, or none saved)."""
    from curiosity.rewards.questions import QuestionSchedule

    if not (config.uses_questions and (run_dir / rundir.QUESTIONS).is_file()):
        return None
    schedule = QuestionSchedule.from_state_dict(rundir.read_json(run_dir / rundir.QUESTIONS))
    schedule.n_envs = 1
    return schedule


class Display:
    """The scene at a display resolution of its own, drawn at given positions (the world of
    the policy's env is left alone).

    Args:
        size: Side of the square frames, in pixels.
    """

    def __init__(self, size: int) -> None:
        from curiosity.env.physics import ClevrPhysics
        from curiosity.env.render import SceneRenderer
        from curiosity.env.scene_xml import SceneOptions

        # an env's default scene and renderer, at this resolution ("fast": no shadows)
        self.physics = ClevrPhysics(SceneOptions(shadows=False, offscreen_size=size))
        self._renderer = SceneRenderer(self.physics.model, size, "fast")

    def frame(self, xy: NDArray[np.float64], agent: NDArray[np.float64]) -> NDArray[np.uint8]:
        """The scene with the objects at ``xy`` (their first two columns) and the point mass
        at ``agent``, as a fresh (size, size, 3) array."""
        self.physics.reset(np.asarray(xy)[:, :2])
        self.physics.teleport_agent(np.asarray(agent)[:2])
        return self._renderer.render(self.physics.data).copy()

    def close(self) -> None:
        """Release the GL context."""
        self._renderer.close()


def _play(
    trained: TrainedPolicy,
    schedule: QuestionSchedule | None,
    display: Display,
    header: str,
    episodes: int,
    deterministic: bool,
) -> tuple[list[Any], list[bool]]:
    """Play the episodes; returns the GIF's frames and whether each episode was solved."""
    from curiosity.env.clevr_env import ClevrRobotEnv
    from curiosity.lang import GroundTruthAnswerer, SceneBatch

    venv, model = trained.venv, trained.model
    oracle = GroundTruthAnswerer()
    # vec_env="dummy": a DummyVecEnv of ClevrRobotEnv
    env = cast(ClevrRobotEnv, cast("DummyVecEnv", venv).envs[0].unwrapped)
    obs = venv.reset()
    positions = env.object_positions
    goal, ret, step = env.task.description, 0.0, 0
    start = [
        (header, "black"),
        (f"goal: {goal}", "black"),
        (f"episode 1/{episodes}, start", "gray"),
    ]
    images = [compose(display.frame(positions, env.physics.agent_position()), start)]
    successes: list[bool] = []
    while len(successes) < episodes:
        asked = schedule.current_questions() if schedule is not None else []
        action, _ = model.predict(obs, deterministic=deterministic)
        obs, reward, done, infos = venv.step(action)
        info = infos[0]
        after = info["object_positions"]
        ret += float(reward[0])
        step += 1
        lines = [
            (header, "black"),
            (f"goal: {goal}", "black"),
            (f"episode {len(successes) + 1}/{episodes}, step {step}, return {ret:g}", "gray"),
            (f"push: {describe_action(int(action[0]))}", "blue"),
        ]
        if schedule is not None and asked:
            answers = oracle.answer(asked, SceneBatch(positions=np.stack([positions, after])))
            lines += answer_lines(asked, answers)
            schedule.record((answers[0] != answers[1])[None])
        if done[0]:
            success = bool(info.get("is_success", False))
            lines.append(("solved!" if success else "time limit", "green" if success else "gray"))
            successes.append(success)
        images.append(compose(display.frame(after, info["agent_position"]), lines))
        positions = env.object_positions if done[0] else after
        if done[0]:
            goal, ret, step = env.task.description, 0.0, 0
    return images, successes


def answer_lines(asked: list[Question], answers: NDArray[np.bool_]) -> list[tuple[str, str]]:
    """Caption lines of the questions asked at a push: each question, and its answer before and
    after the push (``answers[0]``, ``answers[1]``), in red where the push flipped it."""
    lines = []
    for q, a, b in zip(asked, answers[0], answers[1], strict=True):
        flipped = a != b
        lines.append((f"Q: {q.text}", "black"))
        lines.append(
            (
                f"   {'yes' if a else 'no'} -> {'yes' if b else 'no'}"
                + ("  FLIP" if flipped else ""),
                "red" if flipped else "gray",
            )
        )
    return lines
