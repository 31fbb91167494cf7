"""The configuration of ``ane train-vqa`` and its named recipes, importable without torch (the
command line is generated from it).

A run's set-up is :mod:`vqa.training.train`, its steps :mod:`vqa.training.loop`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Literal

if TYPE_CHECKING:
    from vqa.model.config import ModelConfig

_KEYPOINTS: dict[str, Any] = {
    "coords": True,
    "image_head": "keypoints",
    "cnn_layers": 2,
    "cnn_channels": 32,
    "keypoints": 16,
    "fusion": "product",
    "wordvec_dim": 64,
    "rnn_dim": 64,
    "fc_dims": (256, 256),
    "aux_positions": 10.0,
    "batch_frames": 32,
    "lr": 1e-3,
    "lr_schedule": "cosine",
    "epochs": 11,
    "preload": True,
    "workers": 0,
}
_POSITIONS: dict[str, Any] = {
    **_KEYPOINTS,
    "aux_hidden": (256, 256),
    "position_features": True,
    "position_detach": True,
    "epochs": 7,
}

_REFINED: dict[str, Any] = {**_POSITIONS, "position_refine": 15}

_RELATIONAL: dict[str, Any] = {
    **_POSITIONS,
    "fusion": "relational",
    "fc_dims": (64, 64),
    "aux_parse": 1.0,
}

_GROUNDED: dict[str, Any] = {**_RELATIONAL, "position_refine": 15, "aux_relations": 1.0,
                              "epochs": 5}  # fmt: skip

RECIPES: Mapping[str, Mapping[str, Any]] = MappingProxyType(
    {
        "baseline": MappingProxyType({}),
        "keypoints": MappingProxyType(_KEYPOINTS),
        "positions": MappingProxyType(_POSITIONS),
        "refined": MappingProxyType(_REFINED),
        "relational": MappingProxyType(_RELATIONAL),
        "grounded": MappingProxyType(_GROUNDED),
    }
)
"""Named presets of training fields (``ane train-vqa --recipe``), each applied over a
:class:`TrainConfig` with ``dataclasses.replace`` (:meth:`TrainConfig.with_recipe`; read-only):
``baseline`` is clevr-iep's CNN+LSTM (the :class:`TrainConfig` defaults); ``keypoints`` is the
variant that learns on this project's CPU budget; ``positions`` is ``keypoints`` plus an MLP
position head whose (detached) output the classifier also sees, and reaches the accuracy target
in under 30 minutes on 2 cores; ``refined`` is ``positions`` with a 15 x 15 glimpse refiner on
the predicted positions (:mod:`vqa.model.refine`: position error 0.73 -> 0.31 cm, the exact
executor on them 99.7 % one-hop, flip F1 0.95); ``relational`` is ``positions`` with the
classifier MLP replaced by a learned parser and pair-relation module on those positions
(:mod:`vqa.model.relational`; docs/vqa_model.md); ``grounded`` is ``relational`` with the
glimpse refiner, the relation module supervised by the rule (``aux_relations``) and 5 epochs:
the network itself answers one-, two- and three-hop questions at 99.6 %."""


@dataclass(frozen=True)
class TrainConfig:
    """Everything that determines a training run."""

    data: str
    """The dataset file (``ane generate``); trains on its ``train`` split, validates on ``val``."""
    out: str
    """The run folder, e.g. ``data/checkpoints/NAME``."""
    families: tuple[str, ...] | None = None
    """Question families to train on (None: all the file has)."""
    epochs: int = 30
    """Most passes over the training frames."""
    time_limit_s: float | None = None
    """Stop (evaluate and save) after this much wall time of this invocation; None: no limit."""
    batch_frames: int = 64
    """Frames per batch; every row of each frame is used (clevr-iep: 64 questions)."""
    lr: float = 5e-4
    """Adam learning rate (clevr-iep: 5e-4)."""
    weight_decay: float = 0.0
    """Adam weight decay (clevr-iep: 0)."""
    lr_schedule: Literal["constant", "cosine"] = "constant"
    """``constant`` (clevr-iep) or ``cosine``: ``lr * (1 + cos(pi * step / total)) / 2`` with
    ``total = epochs * batches per epoch`` (by steps, so a run stays reproducible)."""
    patience: int = 5
    """Stop after this many evaluations without a better validation accuracy (0: never)."""
    eval_every: int = 0
    """Evaluate every this many steps (0: at the end of each epoch)."""
    val_frames: int | None = None
    """Validate on the first this many validation frames only (None: all)."""
    amp: Literal["none", "bf16"] = "none"
    """Mixed precision of the training forward pass: ``none`` (fp32) or ``bf16`` (autocast);
    validation, evaluation and the answerer always run in fp32."""
    seed: int = 0
    """The one seed: weight initialisation and frame order."""
    threads: int | None = None
    """torch intra-op threads (None: every CPU this process may use)."""
    workers: int = 1
    """DataLoader worker processes reading frames (0: read in the training process)."""
    preload: bool = False
    """Read the training and validation frames into memory at the start (H*W*3 bytes per
    frame); reading per item from the file (with ``workers``) is the default."""
    device: str = "cpu"
    """``cpu`` or ``cuda`` (``cuda:N``)."""
    log_every: int = 50
    """Write the training loss to TensorBoard every this many steps."""
    coords: bool = False
    """Model: append x/y coordinate channels to the image input."""
    fusion: Literal["concat", "film", "product", "relational"] = "concat"
    """Model: ``concat`` (CNN+LSTM baseline), ``film`` (the question modulates conv blocks),
    ``product`` (Hadamard product of question and image projections) or ``relational`` (a
    learned parser and pair-relation module on the predicted positions; needs
    ``position_features``)."""
    film_layers: int = 1
    """Model: with FiLM, how many of the last conv blocks are modulated."""
    cnn_layers: int = 4
    """Model: stride-2 conv blocks (4: 64 -> 4 pixels)."""
    cnn_channels: int = 128
    """Model: channels of each conv block."""
    cnn_proj_dim: int = 512
    """Model: channels of the 1x1 projection after the conv blocks (0: none)."""
    image_head: Literal["flatten", "keypoints"] = "flatten"
    """Model: ``flatten`` (the baseline) or ``keypoints`` (spatial soft-argmax)."""
    keypoints: int = 16
    """Model: heat maps of the keypoint head."""
    aux_positions: float = 0.0
    """Weight of the auxiliary loss: mean squared error of the objects' table (x, y) predicted
    from the per-frame image features (0: off; answers alone, as the baseline)."""
    aux_parse: float = 0.0
    """Weight of the auxiliary parse loss of ``fusion relational``: cross-entropy of its parser
    against each question's program (anchor, relation and target of each hop; 0: off, the
    parse is learned from the answers alone)."""
    aux_relations: float = 0.0
    """Weight of the auxiliary relation loss of ``fusion relational``: binary cross-entropy of
    its pair-relation module on the frame's true positions against the world's relation rule
    (0: off, the rule is learned from the answers alone; a deviation, as ``aux_parse``)."""
    aux_hidden: tuple[int, ...] = ()
    """Model: hidden sizes of the position head (empty: one Linear layer on the image
    features)."""
    position_features: bool = False
    """Model: the classifier also sees the position head's predicted positions (needs
    ``aux_positions`` > 0)."""
    position_detach: bool = False
    """Model: with ``position_features``, the classifier's copy of the predicted positions
    carries no gradient, so only the auxiliary loss trains the position head."""
    position_refine: int = 0
    """Model: side in pixels of a glimpse around each predicted position from which a small
    net regresses its correction (0: none; :mod:`vqa.model.refine`); trained by the same
    auxiliary loss on the refined positions, which the classifier then reads (needs
    ``position_features``)."""
    wordvec_dim: int = 300
    """Model: word embedding size."""
    rnn_dim: int = 256
    """Model: LSTM hidden size."""
    rnn_layers: int = 2
    """Model: LSTM layers."""
    rnn_forget_bias: float = 0.0
    """Model: initial LSTM forget-gate bias (0: PyTorch's default initialisation)."""
    question_pool: Literal["last", "max"] = "last"
    """Model: ``last`` (the LSTM output at the last token, clevr-iep) or ``max`` (max over the
    question's outputs)."""
    fc_dims: tuple[int, ...] = (1024,)
    """Model: hidden sizes of the classifier MLP (with ``relational``: of the pair-relation
    MLP)."""
    classifier_dropout: float = 0.0
    """Model: dropout in the classifier MLP."""

    def __post_init__(self) -> None:
        for name in ("epochs", "batch_frames", "log_every", "cnn_layers", "cnn_channels",
                     "wordvec_dim", "rnn_dim", "rnn_layers"):  # fmt: skip
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be at least 1, got {getattr(self, name)}")
        if self.aux_positions < 0:
            raise ValueError(f"aux_positions must not be negative, got {self.aux_positions}")
        if (self.position_features or self.aux_hidden) and not self.aux_positions:
            raise ValueError("position_features and aux_hidden need the auxiliary position loss "
                             "(aux_positions > 0)")  # fmt: skip
        self._check_refine()
        self._check_relational()
        if any(int(d) < 1 for d in self.aux_hidden):
            raise ValueError(f"aux_hidden sizes must be at least 1, got {list(self.aux_hidden)}")
        if self.lr <= 0:
            raise ValueError(f"lr must be positive, got {self.lr}")
        if self.lr_schedule not in ("constant", "cosine"):
            raise ValueError(
                f"lr_schedule must be 'constant' or 'cosine', got {self.lr_schedule!r}"
            )
        if self.amp not in ("none", "bf16"):
            raise ValueError(f"amp must be 'none' or 'bf16', got {self.amp!r}")
        if self.workers < 0 or self.patience < 0 or self.eval_every < 0:
            raise ValueError("workers, patience and eval_every must not be negative")
        if self.threads is not None and self.threads < 1:
            raise ValueError(f"threads must be at least 1, got {self.threads}")
        if self.time_limit_s is not None and self.time_limit_s <= 0:
            raise ValueError(f"time limit must be positive, got {self.time_limit_s}")
        if self.families is not None:
            object.__setattr__(self, "families", tuple(self.families))
        object.__setattr__(self, "fc_dims", tuple(int(d) for d in self.fc_dims))
        object.__setattr__(self, "aux_hidden", tuple(int(d) for d in self.aux_hidden))

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready types (tuples become lists)."""
        out = asdict(self)
        out["families"] = list(self.families) if self.families is not None else None
        out["fc_dims"] = list(self.fc_dims)
        out["aux_hidden"] = list(self.aux_hidden)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """Inverse of :meth:`to_dict` (unknown keys are an error)."""
        names = {f.name for f in fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f"unknown training config fields: {sorted(unknown)}")
        values = dict(data)
        if values.get("families") is not None:
            values["families"] = tuple(values["families"])
        for name in ("fc_dims", "aux_hidden"):
            if name in values:
                values[name] = tuple(values[name])
        return cls(**values)

    def with_recipe(self, name: str) -> TrainConfig:
        """This config with the fields of recipe ``name`` (:data:`RECIPES`) replaced.

        Raises:
            ValueError: An unknown recipe, or a config the recipe makes invalid.
        """
        if name not in RECIPES:
            raise ValueError(f"unknown recipe {name!r}; expected one of {tuple(RECIPES)}")
        return dataclasses.replace(self, **RECIPES[name])

    def _check_relational(self) -> None:
        if self.fusion == "relational" and not self.position_features:
            raise ValueError("fusion relational answers from the predicted positions: it needs "
                             "position_features (e.g. --recipe relational)")  # fmt: skip
        for name in ("aux_parse", "aux_relations"):
            weight = getattr(self, name)
            if weight < 0 or (weight and self.fusion != "relational"):
                raise ValueError(f"{name} must be >= 0 and needs fusion relational, got "
                                 f"{weight} with fusion {self.fusion}")  # fmt: skip

    def _check_refine(self) -> None:
        refine = self.position_refine
        if refine and not self.position_features:
            raise ValueError("position_refine refines the positions the classifier reads: it "
                             "needs position_features (e.g. --recipe positions)")  # fmt: skip
        if refine and (refine < 3 or refine % 2 == 0):
            raise ValueError(f"position_refine must be odd and at least 3, got {refine}")

    def _refiner_kwargs(self) -> dict[str, Any]:
        if not self.position_refine:
            return {"position_refine": 0, "position_camera": []}
        from curiosity.env.render import object_plane_homography

        camera = [float(c) for c in object_plane_homography().ravel()]
        return {"position_refine": self.position_refine, "position_camera": camera}

    def model_config(self, vocab_size: int, image_size: int, objects: int = 0) -> ModelConfig:
        """The model's :class:`~vqa.model.ModelConfig` (of :meth:`model_kwargs`)."""
        from vqa.model.config import ModelConfig

        return ModelConfig.from_kwargs(self.model_kwargs(vocab_size, image_size, objects))

    def model_kwargs(self, vocab_size: int, image_size: int, objects: int = 0) -> dict[str, Any]:
        """The flat :class:`~vqa.model.CnnLstm` constructor arguments, as the checkpoint stores
        them (``objects``: for the position head; the other arguments take their defaults)."""
        return {
            "image_head": self.image_head, "keypoints": self.keypoints,
            "position_outputs": 2 * objects if self.aux_positions else 0,
            "position_hidden": list(self.aux_hidden), "position_features": self.position_features,
            "position_detach": self.position_detach, **self._refiner_kwargs(),
            "vocab_size": vocab_size, "image_size": image_size, "wordvec_dim": self.wordvec_dim,
            "rnn_dim": self.rnn_dim, "rnn_layers": self.rnn_layers,
            "rnn_forget_bias": self.rnn_forget_bias, "question_pool": self.question_pool,
            "cnn_layers": self.cnn_layers,
            "cnn_channels": self.cnn_channels, "cnn_proj_dim": self.cnn_proj_dim,
            "coords": self.coords, "fusion": self.fusion, "film_layers": self.film_layers,
            "fc_dims": list(self.fc_dims), "classifier_dropout": self.classifier_dropout,
        }  # fmt: skip
