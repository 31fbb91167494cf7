"""The configuration of ``ane train-vqa`` and its named recipes, importable without torch (the
command line is generated from it).

The training fields are written here; the model's are :class:`~vqa.model.config.ModelConfig`'s
parts', held by their flat names in :attr:`TrainConfig.model` (fields, defaults, documentation
and checks written once, in :mod:`vqa.model.config`). A run's set-up is
:mod:`vqa.training.train`, its steps :mod:`vqa.training.loop`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Any, Literal

from curiosity.errors import InputError
from vqa.model.config import CHOSEN_NAMES, ModelConfig, flat_defaults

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
    "position_hidden": (256, 256),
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

_GROUNDED: dict[str, Any] = {
    **_RELATIONAL,
    "position_refine": 15,
    "aux_relations": 1.0,
    "epochs": 5,
}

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
"""Named presets of training and model fields by their flat names (``ane train-vqa --recipe``),
each applied over a :class:`TrainConfig` with :meth:`TrainConfig.replace`
(:meth:`TrainConfig.with_recipe`; read-only):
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

DEFAULT_RECIPE = "grounded"
"""The recipe of a new run without ``--recipe`` (``ane train-vqa``, ``ane demo``): the one that
learns best in this project's CPU budget (docs/vqa_model.md); ``--recipe baseline`` is
clevr-iep's CNN+LSTM, the TrainConfig defaults."""


_HEAD_NEEDS_LOSS = " (a position head comes with the auxiliary position loss, aux_positions > 0)"


def check_device_name(name: str) -> None:
    """Refuse a device name torch does not take here (``cpu``, ``cuda`` or ``cuda:N``).

    Raises:
        InputError: Any other name.
    """
    kind, _, index = name.partition(":")
    if kind == "cpu" and not index or kind == "cuda" and (not index or index.isdigit()):
        return
    raise InputError(f"unknown device {name!r}; expected cpu, cuda or cuda:N")


_NOMINAL_CAMERA = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
"""A stand-in for the camera's homography when a config is checked without a dataset."""


@dataclass(frozen=True)
class TrainConfig:
    """Everything that determines a training run.

    Its flat form (:meth:`to_dict`, ``config.json``, the ``ane train-vqa`` flags) has one key
    per training field and one per name of :attr:`model`.
    """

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
    aux_positions: float = 0.0
    """Weight of the auxiliary loss: mean squared error of the objects' table (x, y) predicted
    from the per-frame image features (0: off; answers alone, as the baseline). The model has
    its position head (two outputs per object of the dataset) only with this loss."""
    aux_parse: float = 0.0
    """Weight of the auxiliary parse loss of ``fusion relational``: cross-entropy of its parser
    against each question's program (anchor, relation and target of each hop; 0: off, the
    parse is learned from the answers alone)."""
    aux_relations: float = 0.0
    """Weight of the auxiliary relation loss of ``fusion relational``: binary cross-entropy of
    its pair-relation module on the frame's true positions against the world's relation rule
    (0: off, the rule is learned from the answers alone; a deviation, as ``aux_parse``)."""
    model: Mapping[str, Any] = field(default_factory=dict)
    """The model's own arguments by their flat names (:data:`~vqa.model.config.CHOSEN_NAMES`:
    ``cnn_layers``, ``fusion``, ...), documented and checked by the parts of
    :class:`~vqa.model.config.ModelConfig`; those not given take its defaults (normalised to
    all of them, tuples as lists). The dataset sets the others (:meth:`model_config`)."""

    def __post_init__(self) -> None:
        for name in ("epochs", "batch_frames", "log_every"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"{name} must be at least 1, got {getattr(self, name)}")
        if self.aux_positions < 0:
            raise InputError(f"aux_positions must not be negative, got {self.aux_positions}")
        if self.lr <= 0:
            raise InputError(f"lr must be positive, got {self.lr}")
        if self.lr_schedule not in ("constant", "cosine"):
            raise InputError(
                f"lr_schedule must be 'constant' or 'cosine', got {self.lr_schedule!r}"
            )
        if self.amp not in ("none", "bf16"):
            raise InputError(f"amp must be 'none' or 'bf16', got {self.amp!r}")
        if self.workers < 0 or self.patience < 0 or self.eval_every < 0:
            raise InputError("workers, patience and eval_every must not be negative")
        if self.threads is not None and self.threads < 1:
            raise InputError(f"threads must be at least 1, got {self.threads}")
        if self.time_limit_s is not None and self.time_limit_s <= 0:
            raise InputError(f"time limit must be positive, got {self.time_limit_s}")
        check_device_name(self.device)
        if self.families is not None:
            object.__setattr__(self, "families", tuple(self.families))
        unknown = sorted(set(self.model) - set(CHOSEN_NAMES))
        if unknown:
            raise InputError(f"unknown model fields: {unknown} (expected some of {CHOSEN_NAMES})")
        object.__setattr__(self, "model", {**flat_defaults(), **self.model})
        nominal = self._checked_model()
        flat = nominal.to_kwargs()
        object.__setattr__(self, "model", {name: flat[name] for name in CHOSEN_NAMES})
        for name in ("aux_parse", "aux_relations"):
            weight = getattr(self, name)
            if weight < 0 or (weight and nominal.fusion.kind != "relational"):
                raise InputError(
                    f"{name} must be >= 0 and needs fusion relational, got {weight} with fusion "
                    f"{nominal.fusion.kind}"
                )

    def _checked_model(self) -> ModelConfig:
        """The model of a nominal dataset (one word, the smallest frames its conv blocks take,
        one object, a stand-in camera): the model's own checks of :attr:`model`."""
        layers = self.model["cnn_layers"]
        size = 2 ** int(layers) if int(layers) >= 1 else 2
        try:
            return self.model_config(1, size, objects=1, camera=_NOMINAL_CAMERA)
        except (TypeError, ValueError) as error:
            hint = "" if self.aux_positions else _HEAD_NEEDS_LOSS
            raise InputError(f"{error}{hint}") from None

    def to_dict(self) -> dict[str, Any]:
        """The flat form, in plain JSON-ready types (tuples become lists): the training fields,
        then the model's (``config.json``, a checkpoint's ``train_config``)."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "model"}
        out["families"] = list(self.families) if self.families is not None else None
        return {**out, **self.model}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TrainConfig:
        """Inverse of :meth:`to_dict` (unknown keys are an error). The flat form of older runs,
        which named ``position_hidden`` ``aux_hidden``, is read too.

        Raises:
            InputError: Unknown keys, or an invalid config.
        """
        values = dict(data)
        if "aux_hidden" in values:  # the one name the flat form of older runs spelled otherwise
            legacy = values.pop("aux_hidden")
            values.setdefault("position_hidden", legacy)
        model = dict(values.pop("model", {}))
        model.update({k: values.pop(k) for k in list(values) if k in CHOSEN_NAMES})
        names = {f.name for f in fields(cls)} - {"model"}
        unknown = set(values) - names
        if unknown:
            raise InputError(f"unknown training config fields: {sorted(unknown)}")
        if values.get("families") is not None:
            values["families"] = tuple(values["families"])
        return cls(**values, model=model)

    def replace(self, **changes: Any) -> TrainConfig:
        """This config with fields replaced, training and model ones alike by their flat names
        (as ``dataclasses.replace`` with the flat form).

        Raises:
            InputError: Unknown names, or a config the changes make invalid.
        """
        return TrainConfig.from_dict({**self.to_dict(), **changes})

    def with_recipe(self, name: str) -> TrainConfig:
        """This config with the fields of recipe ``name`` (:data:`RECIPES`) replaced.

        Raises:
            InputError: An unknown recipe, or a config the recipe makes invalid.
        """
        if name not in RECIPES:
            raise InputError(f"unknown recipe {name!r}; expected one of {tuple(RECIPES)}")
        return self.replace(**RECIPES[name])

    def model_config(
        self,
        vocab_size: int,
        image_size: int,
        objects: int = 0,
        camera: tuple[float, ...] | None = None,
    ) -> ModelConfig:
        """The model trained on a dataset of ``vocab_size`` words, ``image_size`` pixel frames and
        ``objects`` objects: :attr:`model` with the arguments the dataset sets
        (:data:`~vqa.model.config.DATA_NAMES`). The position head has two outputs per object
        with ``aux_positions``, none without; a refiner reads ``camera`` (default: the
        renderer's plane homography).

        Raises:
            InputError: The model's parts reject the combination.
        """
        refine = bool(self.model["position_refine"])
        if refine and camera is None:
            from curiosity.env.render import object_plane_homography

            camera = tuple(float(c) for c in object_plane_homography().ravel())
        return ModelConfig.from_kwargs(
            {
                **self.model,
                "vocab_size": vocab_size,
                "image_size": image_size,
                "position_outputs": 2 * objects if self.aux_positions else 0,
                "position_camera": list(camera) if refine and camera is not None else [],
            }
        )

    def model_kwargs(self, vocab_size: int, image_size: int, objects: int = 0) -> dict[str, Any]:
        """The flat :class:`~vqa.model.CnnLstm` constructor arguments of :meth:`model_config`,
        as the checkpoint stores them."""
        return self.model_config(vocab_size, image_size, objects).to_kwargs()
