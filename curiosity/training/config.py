"""The one configuration of ``ane train``."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, fields, replace
from typing import Any, Literal, get_args

from curiosity.errors import InputError
from curiosity.world import EPISODE_STEPS

Task = Literal["goal", "ordering", "none"]
Rung = Literal["full", "r1", "r3", "r10"]
Method = Literal["ppo", "ane", "ane-icm", "icm", "rnd"]
AnswerNoise = Literal["none", "symmetric", "band"]
Hops = Literal[1, 2, 3]
RetireRate = Literal["rollouts", "asked"]
PoolDedup = Literal["program", "answers"]
Observation = Literal["pixels", "state"]
Multisamples = Literal[0, 1, 2, 4, 8, 16]
VecEnv = Literal["batched", "dummy", "subproc"]
GaeMode = Literal["episodic", "non-episodic", "two-stream"]
"""The choices of :class:`TrainConfig`'s fields, each written once: the annotation of its field
(and so the choices of its ``ane train`` flag); the tuples below are derived from them."""

TASKS: tuple[Task, ...] = get_args(Task)
RUNGS: tuple[Rung, ...] = get_args(Rung)
"""The ordering ladder's rungs (the same as :data:`curiosity.env.tasks.RUNGS`, tested; kept here
so that reading a config imports no world code)."""
METHODS: tuple[Method, ...] = get_args(Method)
QUESTION_METHODS: tuple[Method, ...] = ("ane", "ane-icm")
"""The methods that ask questions (Ask & Explore)."""
ANSWER_NOISES: tuple[AnswerNoise, ...] = get_args(AnswerNoise)
HOPS: tuple[Hops, ...] = get_args(Hops)
RETIRE_RATES: tuple[RetireRate, ...] = get_args(RetireRate)
POOL_DEDUPS: tuple[PoolDedup, ...] = get_args(PoolDedup)
OBSERVATIONS: tuple[Observation, ...] = get_args(Observation)
MULTISAMPLES: tuple[Multisamples, ...] = get_args(Multisamples)
VEC_ENVS: tuple[VecEnv, ...] = get_args(VecEnv)
GAE_MODES: tuple[GaeMode, ...] = get_args(GaeMode)
DEVICES: tuple[str, ...] = ("cpu", "cuda", "cuda:N", "auto")
"""The devices a run may name (``cuda:N``: any ``cuda:`` index; ``auto``: a GPU where one is
visible)."""
AUTHORS_MINIBATCH = 16
"""PPO minibatch of the authors' code (128 steps x 1 env / 8 minibatches): the default."""
PAPER_GOAL = "There is a green sphere; are there any rubber cyan balls in front of it?"
"""The dense goal of the paper's figure 2."""
OPERATIONAL: tuple[str, ...] = ("threads", "device", "vec_env", "workers", "checkpoint_every")
"""Config fields that do not change what a run learns: ignored when matching a stored run."""
CURIOSITY_SEED_OFFSET = 1
"""A run's ICM or RND module draws its weights after ``torch.manual_seed(seed + this)``."""
CRITIC_SEED_OFFSET = 2
"""A run's intrinsic critic (two-stream GAE) has its own generator, seeded ``seed + this``."""
EVALUATION_SEED_OFFSET = 10_000
"""Evaluation episodes (``ane evaluate``, videos) are seeded ``seed + this`` by default, far from
the seeds of the run's own envs."""


def answer_sources() -> tuple[str, ...]:
    """``oracle`` and the names of the registered learned answer sources (read from the
    installed packages' metadata; nothing is imported)."""
    from importlib.metadata import entry_points

    return ("oracle", *sorted(ep.name for ep in entry_points(group="ane.answerers")))


@dataclass(frozen=True)
class TrainConfig:
    """A training run. Defaults follow the paper (appendix B/C, table 1) and the authors' PPO.

    Attributes:
        task: ``goal`` (dense), ``ordering`` (sparse) or ``none``.
        goal: Goal text of the goal task; None samples one per episode from ``goal_family``.
        goal_family: Family of sampled goals (``one_hop`` ...), used when ``goal`` is None.
        rung: Rung of the ordering task's sparsity ladder (``full``: the headline rule;
            ``r1``, ``r3``, ``r10``: looser direction tolerances, chosen for random-policy
            success of about 1%, 3% and 10% per episode; :data:`curiosity.env.tasks.LADDER`).
        method: ``ppo`` (no bonus), ``ane`` (paper eq. 1), ``ane-icm`` (the released code:
            ICM plus 10 per flip, one question per step), ``icm`` or ``rnd``.
        answers: ``oracle`` (the ground-truth labelling function) or a registered learned
            answerer such as ``vqa`` (needs ``vqa_checkpoint``).
        vqa_checkpoint: Checkpoint of the learned answerer.
        answer_noise: ``none`` (the default: answers as the source gives them), or errors added
            to the ground truth (a deviation, for the ``noise`` study;
            :mod:`curiosity.rewards.noise`): ``symmetric`` (each answer wrong with probability
            ``noise_rate``) or ``band`` (answers within ``noise_band`` metres of a relation's
            edge are coin flips). Needs ``answers=oracle``; the realised error rate and flip
            precision and recall against the truth are logged as a learned answerer's.
        noise_rate: The error probability of ``symmetric`` answer noise, in (0, 0.5].
        noise_band: The margin (metres) of ``band`` answer noise (0.02: the band that holds 93%
            of the default VQA model's one-hop errors).
        hops: Hops of the Ask & Explore questions (1, 2 or 3).
        questions_per_step: ``n`` of Algorithm 1.
        pool_size: ``M``, questions in the pool S.
        alpha: Retirement threshold of a question's flip rate.
        retire_rate: ``rollouts`` (Algorithm 1: flips / (rollouts * envs)) or ``asked``
            (flips per time asked, a deviation: with a lower ``alpha`` it can actually retire
            questions, whose flip rates are about 4-5%).
        pool_dedup: ``program`` (the paper: S holds distinct programs) or ``answers`` (a
            deviation: one question per answer function, since e.g. "j right of i" and "i left
            of j" are one).
        bonus: Intrinsic reward per answer flip (``ane-icm``: 10, as the released code).
        int_coef: Weight of the normalised intrinsic reward added to the extrinsic one.
        normalize_intrinsic: Divide intrinsic rewards by the running std of their discounted
            sums (RND / ICM reference code); extrinsic rewards are never normalised.
        intrinsic_only: Train on the intrinsic reward alone (pure exploration, appendix C.3);
            extrinsic return and success are still logged.
        obs: ``pixels`` (64x64 RGB, no grey-scaling) or ``state`` (object centres).
        resolution: Pixel observation size.
        multisamples: MSAA samples of the rendered frames (4, MuJoCo's default and that of
            the VQA datasets; 0 renders about 3x faster on a software renderer but gives other
            images, so a VQA model trained on 4 sees a shift).
        max_episode_steps: Time limit of an episode.
        steps: Total environment steps (over all envs).
        envs: Parallel environments.
        vec_env: ``batched`` (default: the worlds stepped together by ``workers`` processes,
            :class:`~curiosity.training.vec_env.ClevrVecEnv`), or SB3's reference paths
            ``dummy`` (one wrapped env after another in this process) and ``subproc`` (one
            process per env). All three give the same run for the same seed.
        workers: Worker processes of the ``batched`` vec env besides the training process,
            which steps a share of the worlds itself (None: one per further core; 0: every
            world in the training process).
        seed: The one seed: envs, policy, schedule, curiosity modules.
        n_steps: Rollout length per env (the paper's 128; also K of Algorithm 1).
        n_epochs: PPO epochs per rollout; None = 3 (AnE, ICM, PPO) or 4 (RND), as the paper.
        batch_size: PPO minibatch; None = 16 (:data:`AUTHORS_MINIBATCH`, the authors' size,
            capped at n_steps * envs), which the minibatch study measured better than 8
            minibatches per rollout for every method (docs/results.md).
        aux_batch_size: Minibatch of the curiosity module's (ICM, RND) and the intrinsic
            critic's updates; None = PPO's ``batch_size`` (the authors' coupling, and every
            committed study's). A deviation offered for speed: at 128 the module's update costs
            about a third of its cost at 16 (docs/training.md), with fewer, larger steps.
        learning_rate: Adam learning rate (authors: 1e-4).
        gamma: Discount.
        gae_lambda: GAE lambda.
        clip_range: PPO clip.
        ent_coef: Entropy bonus.
        vf_coef: Value-loss weight.
        max_grad_norm: Gradient clipping (SB3 default; the authors had none).
        gae: ``two-stream`` (the default, RND's: the extrinsic reward's GAE episodic on SB3's
            value head, the intrinsic reward's non-episodic on a second critic, the advantage
            their sum; with no intrinsic reward, e.g. ``ppo``, the same as ``episodic``),
            ``non-episodic`` (as the authors' code: every done ignored, so the return runs on
            into the next episode and ending an episode by success does not end the intrinsic
            return) or ``episodic`` (returns and advantages stop at true episode ends,
            truncation bootstrapped). The default, a deviation from the authors' code, was
            chosen by the ``defaults`` study and its two-stream check, every method measured
            (docs/results.md#defaults-decided-by-evidence).
        hidden: Width of the policy and value heads after the NatureCNN / MLP features.
        threads: Torch threads (None: every CPU this process may use).
        device: ``cpu``, ``cuda`` (``cuda:N``) or ``auto`` (a GPU where one is visible): the
            policy, the ICM/RND module and a learned answerer all run there.
        checkpoint_every: Save a resumable checkpoint every this many rollouts.
    """

    task: Task = "goal"
    goal: str | None = PAPER_GOAL
    goal_family: str = "one_hop"
    rung: Rung = "full"
    method: Method = "ane"
    answers: str = "oracle"
    vqa_checkpoint: str | None = None
    answer_noise: AnswerNoise = "none"
    noise_rate: float = 0.0
    noise_band: float = 0.02
    hops: Hops = 1
    questions_per_step: int = 1
    pool_size: int = 256
    alpha: float = 0.9
    retire_rate: RetireRate = "rollouts"
    pool_dedup: PoolDedup = "program"
    bonus: float | None = None
    int_coef: float = 1.0
    normalize_intrinsic: bool = True
    intrinsic_only: bool = False
    obs: Observation = "pixels"
    resolution: int = 64
    multisamples: Multisamples = 4
    max_episode_steps: int = EPISODE_STEPS
    steps: int = 100_000
    envs: int = 8
    vec_env: VecEnv = "batched"
    workers: int | None = None
    seed: int = 0
    n_steps: int = 128
    n_epochs: int | None = None
    batch_size: int | None = None
    aux_batch_size: int | None = None
    learning_rate: float = 1e-4
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.1
    ent_coef: float = 0.001
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    gae: GaeMode = "two-stream"
    hidden: int = 512
    threads: int | None = None
    device: str = "cpu"
    checkpoint_every: int = 10

    def __post_init__(self) -> None:
        checks = [
            *_ladder_checks(self),
            *_setup_checks(self),
            *_size_checks(self),
            *_question_checks(self),
            *_answer_checks(self),
            *_goal_checks(self),
        ]
        for ok, message in checks:
            if not ok:
                raise InputError(message)

    @property
    def uses_questions(self) -> bool:
        """Whether the method asks questions (Ask & Explore)."""
        return self.method in QUESTION_METHODS

    def resolved(self) -> TrainConfig:
        """The config with every None default filled in (what the run actually uses)."""
        n_epochs = self.n_epochs or (4 if self.method == "rnd" else 3)
        batch = self.batch_size or min(AUTHORS_MINIBATCH, self.n_steps * self.envs)
        default_bonus = 10.0 if self.method == "ane-icm" else 1.0
        bonus = self.bonus if self.bonus is not None else default_bonus
        goal = self.goal if self.task == "goal" else None
        aux_batch = self.aux_batch_size or batch
        return replace(
            self,
            n_epochs=n_epochs,
            batch_size=batch,
            aux_batch_size=aux_batch,
            bonus=bonus,
            goal=goal,
        )

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=2, sort_keys=True)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        names = {f.name for f in fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise InputError(f"unknown training config fields {sorted(unknown)}")
        return cls(**data)


Check = tuple[bool, str]
"""A check of a config: whether it holds, and the message of the error if not."""


def spoken(choices: tuple[object, ...]) -> str:
    """``(1, 2, 3)`` -> ``"1, 2 or 3"``: the choices as an error message lists them."""
    *rest, last = map(str, choices)
    return f"{', '.join(rest)} or {last}" if rest else last


def _ladder_checks(c: TrainConfig) -> list[Check]:
    """The task, the rung of the ordering ladder, and the goal only the goal task has."""
    return [
        (c.task in TASKS, f"unknown task {c.task!r}"),
        (c.rung in RUNGS, f"unknown rung {c.rung!r}; expected one of {RUNGS}"),
        (
            c.rung == "full" or c.task == "ordering",
            f"a rung of the ordering ladder was given but the task is {c.task!r}",
        ),
    ]


def _setup_checks(c: TrainConfig) -> list[Check]:
    """The method, the observations, the questions' hops and where the run executes."""
    return [
        (c.method in METHODS, f"unknown method {c.method!r}; expected one of {METHODS}"),
        (c.obs in OBSERVATIONS, f"unknown observation type {c.obs!r}"),
        (c.hops in HOPS, f"hops must be {spoken(HOPS)}, got {c.hops}"),
        (
            c.multisamples in MULTISAMPLES,
            f"multisamples must be {spoken(MULTISAMPLES)}, got {c.multisamples}",
        ),
        (c.vec_env in VEC_ENVS, f"unknown vec env {c.vec_env!r}; expected one of {VEC_ENVS}"),
        (
            c.workers is None or 0 <= c.workers < c.envs,
            f"workers must be between 0 and envs - 1 ({c.envs - 1}), got {c.workers}",
        ),
        (
            c.device in DEVICES or c.device.startswith("cuda:"),
            f"unknown device {c.device!r}; expected {spoken(DEVICES)}",
        ),
        (c.gae in GAE_MODES, f"unknown gae {c.gae!r}; expected one of {GAE_MODES}"),
    ]


def _size_checks(c: TrainConfig) -> list[Check]:
    """The run's length, its rollouts and minibatches, and Algorithm 1's sizes."""
    rollout = c.n_steps * c.envs
    return [
        (c.steps > 0 and c.envs > 0 and c.n_steps > 0, "steps, envs, n_steps > 0"),
        (
            rollout >= 2,
            f"a rollout needs at least 2 transitions (n_steps x envs), got {rollout}",
        ),
        (
            c.batch_size is None or 2 <= c.batch_size <= rollout,
            f"batch size must be between 2 and n_steps x envs ({rollout}), got {c.batch_size}",
        ),
        (
            c.aux_batch_size is None or 2 <= c.aux_batch_size <= rollout,
            f"aux batch size must be between 2 and n_steps x envs ({rollout}), "
            f"got {c.aux_batch_size}",
        ),
        (c.questions_per_step >= 1, "questions per step must be >= 1"),
        (0.0 < c.alpha <= 1.0, f"alpha must be in (0, 1], got {c.alpha}"),
    ]


def _question_checks(c: TrainConfig) -> list[Check]:
    """How the pool of questions retires and deduplicates them, and who answers them."""
    sources = answer_sources()
    return [
        (
            c.retire_rate in RETIRE_RATES,
            f"unknown retire rate {c.retire_rate!r}; expected {spoken(RETIRE_RATES)}",
        ),
        (
            c.pool_dedup in POOL_DEDUPS,
            f"unknown pool dedup {c.pool_dedup!r}; expected {spoken(POOL_DEDUPS)}",
        ),
        (
            c.answers in sources,
            f"unknown answer source {c.answers!r}; available: {', '.join(sources)}",
        ),
        (
            c.answers == "oracle" or c.vqa_checkpoint is not None,
            f"answers={c.answers!r} needs a checkpoint (--vqa)",
        ),
        (
            c.answers == "oracle" or c.method in QUESTION_METHODS,
            "learned answers are only used by the ane methods",
        ),
    ]


def _answer_checks(c: TrainConfig) -> list[Check]:
    """The noise added to the ground-truth answers."""
    return [
        (
            c.answer_noise in ANSWER_NOISES,
            f"unknown answer noise {c.answer_noise!r}; expected {spoken(ANSWER_NOISES)}",
        ),
        (
            c.answer_noise == "none" or (c.answers == "oracle" and c.uses_questions),
            "answer noise is added to the ground truth: it needs --answers oracle and an ane "
            "method",
        ),
        (
            c.answer_noise != "symmetric" or 0.0 < c.noise_rate <= 0.5,
            f"symmetric answer noise needs --noise-rate in (0, 0.5], got {c.noise_rate}",
        ),
        (
            c.answer_noise != "band" or c.noise_band > 0.0,
            f"band answer noise needs --noise-band > 0 metres, got {c.noise_band}",
        ),
    ]


def _goal_checks(c: TrainConfig) -> list[Check]:
    """The goal text, which only the goal task has (the paper's goal is every config's default)."""
    return [
        (
            c.task == "goal" or c.goal is None or c.goal == PAPER_GOAL,
            f"a goal was given but the task is {c.task!r}",
        )
    ]


def json_config(config: TrainConfig) -> dict[str, Any]:
    """The config as a JSON-ready dict (as ``config.json`` of a run directory stores it)."""
    loaded: dict[str, Any] = json.loads(config.to_json())
    return loaded
