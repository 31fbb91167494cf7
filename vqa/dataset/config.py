"""The configuration of a generated VQA dataset: everything that determines its contents."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields
from typing import Any, Literal, get_args

from curiosity.errors import InputError

SPLITS: tuple[str, ...] = ("train", "val", "test")

RenderQuality = Literal["fast", "original"]
"""How frames are rendered (``curiosity.env.render.RENDER_QUALITIES``, which imports mujoco)."""


def _check_policy(policy: str, digest: str) -> None:
    """A named policy without digest, or a run directory with one."""
    from vqa.policies import POLICIES

    if policy in POLICIES and digest:
        raise InputError(f"policy {policy!r} is a named policy; it takes no digest")
    if policy not in POLICIES and not digest:
        raise InputError(
            f"unknown policy {policy!r}; expected one of {tuple(POLICIES)} or a run "
            "directory (with its policy's digest)"
        )


@dataclass(frozen=True)
class GenerateConfig:
    """What ``ane generate`` makes. Two runs with equal configs write equal datasets.

    Attributes:
        frames: Number of frames (images) in the dataset.
        questions_per_frame: Question/answer rows per frame.
        families: Question families asked, e.g. ``("one_hop",)``; rows are split evenly
            between them and balanced True/False within each.
        resolution: Frame size in pixels (square).
        seed: The one seed every episode, policy and question draw derives from.
        min_pushes: Fewest pushes in an episode (an episode records ``pushes + 1`` frames:
            the start and the state after each push).
        max_pushes: Most pushes in an episode.
        policy: Behaviour policy: ``random``, ``cluster``, ``wall`` or ``mixed``; or a run
            directory of ``ane train``, whose trained agent pushes (then ``policy_digest``).
        policy_digest: With a run directory as ``policy``: the SHA-256 of its ``policy.zip``
            (the weights the dataset was recorded with; generation checks it).
        split_fractions: Fractions of episodes in train / val / test.
        holdout_fraction: Fraction of the 80 (anchor colour, relation, target colour) triples
            that never appear in a training question (0 disables the held-out split).
        render_quality: ``fast`` or ``original`` (see ``curiosity.env.render``).
        compression_level: gzip level of the image chunks (1-9).
    """

    frames: int = 1000
    questions_per_frame: int = 10
    families: tuple[str, ...] = ("one_hop",)
    resolution: int = 64
    seed: int = 0
    min_pushes: int = 4
    max_pushes: int = 16
    policy: str = "mixed"
    policy_digest: str = ""
    split_fractions: tuple[float, float, float] = (0.8, 0.1, 0.1)
    holdout_fraction: float = 0.0
    render_quality: RenderQuality = "fast"
    compression_level: int = 4
    _version: int = field(default=1, repr=False)

    def __post_init__(self) -> None:
        from curiosity.lang import FAMILIES

        if self.frames < 1:
            raise InputError(f"frames must be at least 1, got {self.frames}")
        if self.questions_per_frame < 1:
            raise InputError(
                f"questions per frame must be at least 1, got {self.questions_per_frame}"
            )
        if not self.families:
            raise InputError("at least one question family is needed")
        for family in self.families:
            if family not in FAMILIES:
                raise InputError(f"unknown question family {family!r}; expected one of {FAMILIES}")
        if len(set(self.families)) != len(self.families):
            raise InputError(f"families repeat: {self.families}")
        from curiosity.lang import enumerate_questions

        distinct = len({q.program.key for f in self.families for q in enumerate_questions(f)})
        if self.questions_per_frame > distinct:
            raise InputError(
                f"questions per frame must be at most {distinct}, the number of distinct "
                f"questions of {', '.join(self.families)}; got {self.questions_per_frame}"
            )
        if not 8 <= self.resolution <= 512:
            raise InputError(f"resolution must be between 8 and 512, got {self.resolution}")
        if not 0 <= self.min_pushes <= self.max_pushes:
            raise InputError(
                f"need 0 <= min_pushes <= max_pushes, got {self.min_pushes}, {self.max_pushes}"
            )
        _check_policy(self.policy, self.policy_digest)
        fractions = self.split_fractions
        if len(fractions) != 3 or min(fractions) < 0 or abs(sum(fractions) - 1.0) > 1e-6:
            raise InputError(
                f"split fractions must be 3 non-negative numbers summing to 1, got {fractions}"
            )
        if not 0.0 <= self.holdout_fraction < 1.0:
            raise InputError(f"holdout fraction must be in [0, 1), got {self.holdout_fraction}")
        if self.render_quality not in get_args(RenderQuality):
            raise InputError(
                f"render quality must be 'fast' or 'original', got {self.render_quality!r}"
            )
        if not 1 <= self.compression_level <= 9:
            raise InputError(f"compression level must be 1..9, got {self.compression_level}")

    def to_json(self) -> str:
        """The config as JSON (stored in every dataset file)."""
        return json.dumps(asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> GenerateConfig:
        """Inverse of :meth:`to_json`."""
        data: dict[str, Any] = json.loads(text)
        names = {f.name for f in fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise InputError(f"unknown generator config fields {sorted(unknown)}")
        for key in ("families", "split_fractions"):
            if key in data:
                data[key] = tuple(data[key])
        return cls(**data)
