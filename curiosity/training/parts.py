"""What a training run is made of: its device, question schedule and answers, envs, PPO,
curiosity module, intrinsic normaliser and critic (:class:`Parts`), built fresh from the run's
config; :mod:`curiosity.training.checkpoint` saves and restores them, and
:func:`curiosity.training.run.train` trains them.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import torch

from curiosity.errors import InputError
from curiosity.training import rundir
from curiosity.training.config import CRITIC_SEED_OFFSET, CURIOSITY_SEED_OFFSET, TrainConfig

if TYPE_CHECKING:
    from curiosity.lang.answerer import Answerer
    from curiosity.rewards.flips import AnswerFlipVecEnv
    from curiosity.rewards.questions import QuestionSchedule
    from curiosity.training.critic import IntrinsicCritic


def resolve_device(name: str) -> str:
    """``auto`` -> ``cuda`` where a GPU is visible, else ``cpu``; ``cuda`` needs a GPU.

    Raises:
        ValueError: ``cuda`` (or ``cuda:N``) without a usable GPU, or an unknown name.
    """
    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cpu":
        return name
    if name == "cuda" or name.startswith("cuda:"):
        if not torch.cuda.is_available():
            raise InputError(
                f"--device {name}: no CUDA GPU is visible here; use --device cpu or auto"
            )
        return name
    raise InputError(f"unknown device {name!r}; expected cpu, cuda, cuda:N or auto")


def build_model(config: TrainConfig, venv: Any, device: str) -> Any:
    """The run's PPO (policy, optimiser, schedules) from its config, on ``venv``: SB3's PPO with
    its update made cheaper (:class:`~curiosity.training.ppo.LeanPPO`, the same results)."""
    from curiosity.training.ppo import LeanPPO

    # a resolved() config: its None defaults are filled in
    batch_size, n_epochs = cast(int, config.batch_size), cast(int, config.n_epochs)
    return LeanPPO(
        "CnnPolicy" if config.obs == "pixels" else "MlpPolicy",
        venv,
        n_steps=config.n_steps,
        batch_size=batch_size,
        n_epochs=n_epochs,
        learning_rate=config.learning_rate,
        gamma=config.gamma,
        gae_lambda=config.gae_lambda,
        clip_range=config.clip_range,
        ent_coef=config.ent_coef,
        vf_coef=config.vf_coef,
        max_grad_norm=config.max_grad_norm,
        policy_kwargs={
            "net_arch": {"pi": [config.hidden], "vf": [config.hidden]},
            "optimizer_kwargs": {"fused": True},
        },  # fused Adam: much faster on CPU
        seed=config.seed,
        device=device,
        verbose=0,
    )


class Parts:
    """What a run is made of (built fresh, then possibly restored from a checkpoint).

    Args:
        config: The resolved config.
        run_dir: The run directory (its TensorBoard folder receives the PPO's log).

    Raises:
        ValueError: Parts that refuse the config (e.g. a VQA vocabulary that cannot encode a
            question, or ``--device cuda`` without a GPU).
    """

    def __init__(self, config: TrainConfig, run_dir: Path) -> None:
        from stable_baselines3.common.logger import configure

        from curiosity.rewards.normalize import IntrinsicNormalizer
        from curiosity.training.envs import VecZeroReward, make_vec_env

        self.config = config
        self.device = resolve_device(config.device)
        self.schedule = question_schedule(config) if config.uses_questions else None
        answerer = None
        if self.schedule is not None:
            answerer = run_answerer(config, self.device)
            check = getattr(answerer, "check_questions", None)
            if check is not None:  # e.g. a VQA vocabulary that cannot encode a question
                check(self.schedule.all_questions())
        needs_frames = answerer is not None and "frames" in answerer.requires
        venv = make_vec_env(config, frame_in_info=needs_frames and config.obs == "state")
        self.flip_env = None
        if answerer is not None:
            assert self.schedule is not None  # made with the answerer
            venv = self.flip_env = answer_flips(config, venv, self.schedule, answerer)
        if config.intrinsic_only:
            venv = VecZeroReward(venv)
        self.venv = venv
        self.model = build_model(config, venv, self.device)
        self.model.set_logger(configure(str(run_dir / rundir.TENSORBOARD), ["tensorboard"]))
        self.module = _curiosity_module(config, self.model)
        if self.module is not None:
            self.module.to(self.device)
        self.normalizer = (
            IntrinsicNormalizer(config.envs, config.gamma) if config.normalize_intrinsic else None
        )
        self.critic = _intrinsic_critic(config, self.model, self.module is not None, self.device)


def question_schedule(config: TrainConfig) -> QuestionSchedule:
    """The question schedule of a run that asks questions (its family from ``config.hops``)."""
    from curiosity.lang import family_for_hops
    from curiosity.rewards.questions import QuestionSchedule, ScheduleConfig

    return QuestionSchedule(
        ScheduleConfig(
            family=family_for_hops(config.hops),
            questions_per_step=config.questions_per_step,
            rollout_length=config.n_steps,
            pool_size=config.pool_size,
            alpha=config.alpha,
            rate=config.retire_rate,
            dedup=config.pool_dedup,
        ),
        n_envs=config.envs,
        seed=config.seed,
    )


def run_answerer(config: TrainConfig, device: str) -> Answerer:
    """What answers a run's questions: its answer source, with errors added to the ground truth
    when ``config.answer_noise`` asks for them."""
    from curiosity.training.answerers import make_answerer

    # A learned answerer keeps the image features of the last steps' frames: the state after
    # step t is asked about again before step t + 1.
    options = (
        {} if config.answers == "oracle" else {"device": device, "frame_cache": 4 * config.envs}
    )
    answerer = make_answerer(
        config.answers, config.vqa_checkpoint, cache_size=2 * config.n_steps, **options
    )
    if config.answer_noise == "none":
        return answerer
    from curiosity.rewards.noise import NoisyAnswerer

    return NoisyAnswerer(
        answerer,
        config.answer_noise,
        rate=config.noise_rate,
        band=config.noise_band,
        seed=config.seed,
    )


def answer_flips(
    config: TrainConfig, venv: Any, schedule: QuestionSchedule, answerer: Answerer
) -> AnswerFlipVecEnv:
    """``venv`` wrapped to ask the schedule's questions at every step and count the answers
    that flip; the ground truth is asked beside answers that may differ from it."""
    from curiosity.lang.answerer import GroundTruthAnswerer
    from curiosity.rewards.flips import AnswerFlipVecEnv

    exact = config.answers == "oracle" and config.answer_noise == "none"
    reference = None if exact else GroundTruthAnswerer(cache_size=2 * config.n_steps)
    return AnswerFlipVecEnv(venv, schedule, answerer, reference)


def _has_intrinsic_reward(config: TrainConfig, module: bool) -> bool:
    """Whether a run of the (resolved) config has an intrinsic reward: a curiosity module, or
    a positive bonus per answer flip."""
    return module or (config.uses_questions and (config.bonus or 0.0) > 0)


def _intrinsic_critic(
    config: TrainConfig, model: Any, module: bool, device: str
) -> IntrinsicCritic | None:
    """V_int of two-stream GAE, or None (another mode; or no intrinsic reward, where two-stream
    is episodic GAE and no critic is built)."""
    if config.gae != "two-stream" or not _has_intrinsic_reward(config, module):
        return None
    from curiosity.training.critic import IntrinsicCritic

    return IntrinsicCritic(
        model.observation_space,
        config.hidden,
        lr=config.learning_rate,
        max_grad_norm=config.max_grad_norm,
        device=device,
        seed=config.seed + CRITIC_SEED_OFFSET,
    )


def _curiosity_module(config: TrainConfig, model: Any) -> Any:
    shape = tuple(model.observation_space.shape)
    if config.method in ("icm", "ane-icm"):
        from curiosity.rewards.icm import ICM

        torch.manual_seed(config.seed + CURIOSITY_SEED_OFFSET)
        return ICM(shape, int(model.action_space.n))
    if config.method == "rnd":
        from curiosity.rewards.rnd import RND

        torch.manual_seed(config.seed + CURIOSITY_SEED_OFFSET)
        return RND(shape)
    return None
