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

PANEL_WIDTH = 420
"""Width of the caption panel beside each frame, in pixels."""


def _font(size: int) -> Any:
    from pathlib import Path as _Path

    import matplotlib
    from PIL import ImageFont

    path = _Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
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
    from curiosity.env.clevr_env import ClevrRobotEnv
    from curiosity.io import atomic_output
    from curiosity.lang import GroundTruthAnswerer, SceneBatch
    from curiosity.rewards.questions import QuestionSchedule
    from curiosity.training.policy import TrainedPolicy, read_run_config

    run_dir, path = Path(run_dir), Path(path)
    if path.suffix.lower() != ".gif":
        raise InputError(f"--video {path}: only animated GIFs (.gif) are written")
    if not 64 <= size <= 1024:
        raise InputError(f"the video size must be between 64 and 1024 pixels, got {size}")
    if not path.parent.is_dir():
        raise NoSuchFileError(f"--video: directory {path.parent} does not exist")
    config = read_run_config(run_dir)
    schedule = None
    if config.uses_questions and (run_dir / rundir.QUESTIONS).is_file():
        schedule = QuestionSchedule.from_state_dict(rundir.read_json(run_dir / rundir.QUESTIONS))
        schedule.n_envs = 1
    trained = TrainedPolicy(run_dir, seed)
    venv, model, seed = trained.venv, trained.model, trained.seed
    display = ClevrRobotEnv(obs_type="pixels", resolution=size, task="none")
    oracle = GroundTruthAnswerer()
    images: list[Any] = []
    successes: list[bool] = []
    try:
        # vec_env="dummy": a DummyVecEnv of ClevrRobotEnv
        env = cast(ClevrRobotEnv, cast("DummyVecEnv", venv).envs[0].unwrapped)
        obs = venv.reset()
        positions = env.object_positions
        goal, ret, step = env.task.description, 0.0, 0

        def frame(xy: NDArray[np.float64], agent: NDArray[np.float64]) -> NDArray[np.uint8]:
            display.physics.reset(np.asarray(xy)[:, :2])
            display.physics.teleport_agent(np.asarray(agent)[:2])
            display.load_state_dict(display.state_dict())  # forget the cached frame
            return display.frame().copy()

        header = f"{config.method} on {config.task}" + (
            f" (rung {config.rung})" if config.task == "ordering" else ""
        )
        images.append(
            compose(
                frame(positions, env.physics.agent_position()),
                [
                    (header, "black"),
                    (f"goal: {goal}", "black"),
                    (f"episode 1/{episodes}, start", "gray"),
                ],
            )
        )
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
            if asked:
                scenes = SceneBatch(positions=np.stack([positions, after]))
                answers = oracle.answer(asked, scenes)
                flipped = answers[0] != answers[1]
                for q, a, b, f in zip(asked, answers[0], answers[1], flipped, strict=True):
                    lines.append((f"Q: {q.text}", "black"))
                    lines.append(
                        (
                            f"   {'yes' if a else 'no'} -> {'yes' if b else 'no'}"
                            + ("  FLIP" if f else ""),
                            "red" if f else "gray",
                        )
                    )
                schedule.record(flipped[None])  # type: ignore[union-attr]
            if done[0]:
                success = bool(info.get("is_success", False))
                lines.append(
                    ("solved!" if success else "time limit", "green" if success else "gray")
                )
                successes.append(success)
            images.append(compose(frame(after, info["agent_position"]), lines))
            positions = env.object_positions if done[0] else after
            if done[0]:
                goal, ret, step = env.task.description, 0.0, 0
    finally:
        venv.close()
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
        "seed": seed,
    }
