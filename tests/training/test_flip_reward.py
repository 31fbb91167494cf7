"""The Ask & Explore reward equals eq. 1 on real transitions, across episode boundaries."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

import curiosity
from curiosity.lang import GroundTruthAnswerer, compile_questions, parse_question
from curiosity.rewards.flips import AnswerFlipVecEnv
from curiosity.rewards.questions import QuestionSchedule, ScheduleConfig

# red left, blue right 0.7 apart: "red left of blue" is False until red is pushed +x.
START = np.array([[-0.35, -0.05], [0.35, -0.05], [0.0, 0.45], [-0.4, 0.45], [0.4, 0.45]])
QUESTIONS = [
    "There is a blue sphere; are there any red spheres left of it?",
    "There is a green sphere; are there any purple balls to the left of it?",
]


class _FixedStart(gym.Wrapper):
    def reset(self, **kwargs):
        return self.env.reset(options={"object_positions": START})


def _venv(max_steps: int, obs_type: str = "state") -> DummyVecEnv:
    def make() -> gym.Env:
        return _FixedStart(
            gym.make(
                curiosity.ENV_ID,
                obs_type=obs_type,
                max_episode_steps=max_steps,
                disable_env_checker=True,
            )
        )

    return DummyVecEnv([make, make])


def _schedule(texts: list[str]) -> QuestionSchedule:
    s = QuestionSchedule(
        ScheduleConfig(rollout_length=1, pool_size=4, questions_per_step=2, alpha=1.0),
        n_envs=2,
        seed=0,
    )
    s.questions = [parse_question(t) for t in texts]
    s.table = np.array([[0, 1]])
    s.reserve = []
    return s


def test_flips_count_answer_changes_per_eq_1() -> None:
    venv = AnswerFlipVecEnv(_venv(10), _schedule(QUESTIONS), GroundTruthAnswerer())
    venv.reset()
    compiled = compile_questions([parse_question(t) for t in QUESTIONS])
    before = np.stack([i["object_positions"] for i in venv.venv.reset_infos])
    _, _, _, infos = venv.step(np.array([0 * 8 + 0, 2 * 8 + 1]))  # env0: push red +x
    after = np.stack([i["object_positions"] for i in infos])
    expected = (compiled.answer(before) != compiled.answer(after)).sum(axis=1)
    assert [i["ane_flips"] for i in infos] == expected.tolist()
    assert infos[0]["ane_flips"] >= 1  # red is now left of blue


def test_episode_boundary_uses_the_terminal_state() -> None:
    # one push per episode: every step ends an episode and the next starts from START again
    venv = AnswerFlipVecEnv(_venv(1), _schedule(QUESTIONS), GroundTruthAnswerer())
    venv.reset()
    compiled = compile_questions([parse_question(t) for t in QUESTIONS])
    start_answers = compiled.answer(np.concatenate([START, np.full((5, 1), -0.195)], axis=1))
    for _ in range(3):
        _, _, dones, infos = venv.step(np.array([0, 0]))  # push red +x: flips from START
        assert dones.all()
        for info in infos:
            terminal = compiled.answer(info["object_positions"])
            assert info["ane_flips"] == int((terminal != start_answers).sum()) == 1


def test_learned_answers_are_compared_with_the_reference() -> None:
    class WrongAboutRed:  # a learned answerer that always says "no"
        requires = frozenset({"frames"})

        def answer(self, questions, scenes):
            assert scenes.frames is not None and scenes.frames.dtype == np.uint8
            return np.zeros((scenes.frames.shape[0], len(questions)), bool)

    venv = AnswerFlipVecEnv(
        _venv(5, "pixels"), _schedule(QUESTIONS), WrongAboutRed(), reference=GroundTruthAnswerer()
    )
    venv.reset()
    _, _, _, infos = venv.step(np.array([0, 0]))
    agree, total, true_flips, predicted, both = infos[0]["ane_agreement"]
    assert total == 4 and true_flips == 1 and predicted == 0 and both == 0
    assert infos[0]["ane_flips"] == 0
