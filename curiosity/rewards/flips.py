"""The Ask & Explore reward: r_t = sum_k 1[A(s_t, q_k) != A(s_{t+1}, q_k)] (paper eq. 1).

:class:`AnswerFlipVecEnv` is a ``VecEnvWrapper``: at every step it asks the schedule's ``n``
questions about the state before and after the transition, in every parallel env at once, with
whichever :class:`~curiosity.lang.answerer.Answerer` it is given (the ground truth, or a learned
VQA model that reads frames). It does not change the reward; it writes the flip count into
``info["ane_flips"]`` for the training callback that adds it to the intrinsic reward
(:class:`~curiosity.training.callbacks.IntrinsicReward`).

At an episode boundary the "after" state is the episode's last state (``terminal_observation``
/ the step's info), and the next "before" state is the new episode's first (``reset_infos``).

With a ``reference`` answerer (the ground truth while learning from a VQA model) it also records,
per step, how the learned answers and flips agree with the reference:
``info["ane_agreement"] = (answers_agreeing, answers, true_flips, predicted_flips, both)``.
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from curiosity.lang.answerer import Answerer, SceneBatch
from curiosity.rewards.questions import QuestionSchedule
from curiosity.timing import timed


class AnswerFlipVecEnv(VecEnvWrapper):
    """Counts answer flips of the scheduled questions at every step.

    Args:
        venv: The vectorised env (raw HWC observations, below any transpose wrapper).
        schedule: The shared question schedule (advanced once per step).
        answerer: Gives the answers whose flips are counted.
        reference: Optional second answerer (the ground truth) to compare with.
    """

    def __init__(
        self,
        venv: VecEnv,
        schedule: QuestionSchedule,
        answerer: Answerer,
        reference: Answerer | None = None,
    ) -> None:
        super().__init__(venv)
        self.schedule = schedule
        self.answerer = answerer
        self.reference = reference
        self._needs = set(answerer.requires) | (set(reference.requires) if reference else set())
        self._pixels = len(venv.observation_space.shape or ()) == 3
        self._before: dict[str, NDArray[Any]] = {}
        self.retired_total = 0

    # -- scenes ---------------------------------------------------------------------------------

    def _scene(
        self, infos: list[dict[str, Any]], frames: NDArray[np.uint8] | None
    ) -> dict[str, Any]:
        scene: dict[str, Any] = {}
        if "positions" in self._needs:
            scene["positions"] = np.stack([info["object_positions"] for info in infos])
        if "frames" in self._needs:
            if frames is None:
                if "frame" not in infos[0]:
                    raise ValueError(
                        "a frame-reading answerer needs pixel observations or an env made "
                        "with frame_in_info=True"
                    )
                frames = np.stack([info["frame"] for info in infos])
            scene["frames"] = frames
        return scene

    def reset(self) -> NDArray[Any]:
        obs = cast("NDArray[Any]", self.venv.reset())  # a Box observation space: arrays
        infos = list(self.venv.reset_infos)
        self._before = self._scene(infos, obs if self._pixels else None)
        return obs

    def step_wait(self) -> tuple[NDArray[Any], NDArray[np.float32], NDArray[np.bool_], list[dict]]:
        step_obs, rewards, dones, infos = self.venv.step_wait()
        with timed("answers"):
            return self._count_flips(cast("NDArray[Any]", step_obs), rewards, dones, infos)

    def _count_flips(
        self,
        obs: NDArray[Any],
        rewards: NDArray[np.float32],
        dones: NDArray[np.bool_],
        infos: list[dict[str, Any]],
    ) -> tuple[NDArray[Any], NDArray[np.float32], NDArray[np.bool_], list[dict]]:
        """Ask the questions about the states before and after the step just taken; write each
        env's flips (and agreement with the reference) into its info."""
        frames = None
        if self._pixels and "frames" in self._needs:
            frames = obs.copy()
            for ended in np.flatnonzero(dones):
                frames[ended] = infos[ended]["terminal_observation"]
        after = self._scene(infos, frames)
        questions = self.schedule.current_questions()
        before_answers, after_answers = self._ask(self.answerer, questions, self._before, after)
        flipped = before_answers != after_answers
        if self.reference is not None:
            true_before, true_after = self._ask(self.reference, questions, self._before, after)
            self._agreement(
                infos,
                flipped,
                true_before != true_after,
                np.concatenate([before_answers, after_answers], axis=1),
                np.concatenate([true_before, true_after], axis=1),
            )
        self.retired_total += self.schedule.record(flipped)
        counts = flipped.sum(axis=1)
        for e, info in enumerate(infos):
            info["ane_flips"] = int(counts[e])
        self._before = self._next_before(after, obs, dones)
        return obs, rewards, dones, infos

    @staticmethod
    def _ask(
        answerer: Answerer, questions: list[Any], before: dict[str, Any], after: dict[str, Any]
    ) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
        """(E, n) answers on the states before and after the step, from one answerer call on
        all 2E scenes (one relation computation, or one model call, per step)."""
        wanted = answerer.requires
        scenes = SceneBatch(**{k: np.concatenate([before[k], after[k]]) for k in wanted})
        answers = answerer.answer(questions, scenes)
        half = len(answers) // 2
        return answers[:half], answers[half:]

    def _agreement(
        self,
        infos: list[dict[str, Any]],
        flipped: NDArray[np.bool_],
        true_flips: NDArray[np.bool_],
        learned: NDArray[np.bool_],
        truth: NDArray[np.bool_],
    ) -> None:
        agree = (learned == truth).sum(axis=1)
        for e, info in enumerate(infos):
            info["ane_agreement"] = (
                int(agree[e]),
                int(learned.shape[1]),
                int(true_flips[e].sum()),
                int(flipped[e].sum()),
                int((flipped[e] & true_flips[e]).sum()),
            )

    def _next_before(
        self, after: dict[str, Any], obs: NDArray[Any], dones: NDArray[np.bool_]
    ) -> dict[str, Any]:
        if not dones.any():
            return after
        before = {k: v.copy() for k, v in after.items()}
        reset_infos = self.venv.reset_infos
        for e in np.flatnonzero(dones):
            if "positions" in before:
                before["positions"][e] = reset_infos[e]["object_positions"]
            if "frames" in before:
                before["frames"][e] = obs[e] if self._pixels else reset_infos[e]["frame"]
        return before
