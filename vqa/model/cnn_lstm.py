"""The CNN+LSTM VQA model (Johnson et al. 2017's baseline, image branch trained from pixels).

Defaults follow clevr-iep's ``CnnLstmModel`` (``iep/models/baselines.py``):

* question: ``Embedding(V, 300)`` -> ``LSTM(300, 256, 2 layers)``, the hidden state at the last
  non-``<NULL>`` token (``<END>``) (:mod:`vqa.model.question`);
* image: 4 x [conv 4x4 stride 2 pad 1, BatchNorm, ReLU] with 128 channels (64 -> 4 pixels),
  then clevr-iep's projection, a 1x1 conv to 512 + ReLU, flattened (:mod:`vqa.model.image`);
* fusion: concatenation ``[question; image]`` -> MLP (hidden 1024, ReLU) -> logits
  (:mod:`vqa.model.fusion`).

The head has 2 logits (0 = no, 1 = yes) instead of clevr-iep's 6 (4 specials + no + yes, of
which only 2 are ever targets); the checkpoint keeps the answer vocabulary anyway.

The model is built from a :class:`~vqa.model.config.ModelConfig` of parts. Variants: ``coords``
appends two coordinate channels (x, y in [-1, 1]) to the image input; fusion ``film`` or
``product`` (:mod:`vqa.model.fusion`); image head ``keypoints`` (a spatial soft-argmax);
``position_outputs`` adds a head on the per-frame image features predicting the objects' table
positions, for the auxiliary loss of ``ane train-vqa --aux-positions``: linear by default, an
MLP with ``position_hidden`` hidden sizes. By default answering never uses it; with
``position_features`` the predicted positions are appended to the image features the
classifier sees (a supervised bottleneck: the answer still comes from pixels and the question
alone, end to end, but the network is told which intermediate quantity to compute). Fusion
``relational`` answers from those positions alone, with a learned parser and pair-relation
module in place of the MLP (:mod:`vqa.model.relational`).

Exactness-preserving speed-ups (results equal the plain computation up to float rounding):
each image is encoded once for all the questions asked about it (``row_image``); identical
token rows are encoded once; the LSTM runs only up to the longest question of the batch;
and the first classifier layer, a Linear on ``[q; image]``, is computed as
``W_q q + (W_img image)[row_image]``, so the large image half runs once per frame, not per row.
:meth:`CnnLstm.for_inference` gives the answerers' fast path: a frozen copy with BatchNorm
folded, caching question encodings and frame features (:mod:`vqa.model.inference`).
"""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor, nn

from vqa.model.config import ModelConfig
from vqa.model.fusion import FusionMLP, film_blocks, film_generator
from vqa.model.image import build_stem, coordinate_channels
from vqa.model.inference import InferenceModel
from vqa.model.positions import position_head
from vqa.model.question import QuestionEncoder
from vqa.model.refine import GlimpseRefiner
from vqa.model.relational import RelationalHead


def _config_of(config: ModelConfig | int | None, kwargs: dict[str, Any]) -> ModelConfig:
    if isinstance(config, ModelConfig):
        if kwargs:
            raise TypeError("CnnLstm takes a ModelConfig or keyword arguments, not both")
        return config
    if config is not None:
        if "vocab_size" in kwargs:
            raise TypeError("CnnLstm got multiple values for argument 'vocab_size'")
        kwargs = {"vocab_size": config, **kwargs}
    return ModelConfig.from_kwargs(kwargs)


class CnnLstm(nn.Module):
    """CNN+LSTM yes/no VQA model.

    ``CnnLstm(config)`` builds it from a :class:`~vqa.model.config.ModelConfig`;
    ``CnnLstm(vocab_size, **kwargs)`` and ``CnnLstm(**model_kwargs)`` from the flat keyword
    arguments a checkpoint stores (:data:`~vqa.model.config.FLAT_NAMES`).

    Args:
        config: The model's config, or the vocabulary size (then the other arguments are
            keywords).
        **kwargs: Flat keyword arguments (with an int or no ``config``): the names of
            :data:`~vqa.model.config.FLAT_NAMES`, each documented on its part's field.

    Raises:
        TypeError: Unknown arguments, no vocabulary size, or a config and keywords.
        ValueError: An invalid combination of parts.
    """

    def __init__(self, config: ModelConfig | int | None = None, /, **kwargs: Any) -> None:
        super().__init__()
        config = _config_of(config, kwargs)
        image, fusion, positions = config.image, config.fusion, config.positions
        self.config = config
        self.kwargs: dict[str, Any] = config.to_kwargs()
        self.image_size = image.size
        self.coords = image.coords
        self.fusion = fusion.kind
        self.question = QuestionEncoder.from_config(config.question)
        modulated = fusion.modulated_layers
        self.film_blocks = film_blocks(image, modulated)
        self.film = film_generator(config.question.rnn_dim, image.channels, modulated)
        self.stem, self.proj, self.image_dim = build_stem(image, modulated)
        self.position_features = positions.features
        self.position_detach = positions.detach
        # Modules are initialised in the order that the measured runs used (same seed, same
        # weights): with position features the head first, otherwise the classifier first.
        features_dim = self.image_dim
        self.position_head: nn.Module | None
        if positions.features:
            self.position_head = self._position_head(features_dim)
            self.image_dim += positions.outputs
        self.classifier: FusionMLP | RelationalHead
        if fusion.kind == "relational":
            self.classifier = RelationalHead(
                config.question.rnn_dim, positions.outputs // 2, fusion.fc_dims
            )
        else:
            self.classifier = FusionMLP(
                config.question.rnn_dim,
                self.image_dim,
                fusion.fc_dims,
                fusion.answers,
                fusion.dropout,
                product=fusion.kind == "product",
            )
        if not positions.features:
            self.position_head = self._position_head(features_dim)
        self.refiner: GlimpseRefiner | None = None
        if positions.refine:
            self.refiner = GlimpseRefiner(
                positions.refine, positions.outputs // 2, positions.camera, image.size
            )

    def _position_head(self, in_dim: int) -> nn.Module | None:
        positions = self.config.positions
        if not positions.outputs:
            return None
        return position_head(in_dim, positions.hidden, positions.outputs)

    @classmethod
    def from_config(cls, config: ModelConfig) -> CnnLstm:
        """The model of ``config`` (the same as ``CnnLstm(config)``)."""
        return cls(config)

    def prepare_images(self, images: Tensor) -> Tensor:
        """``(B, 3, H, W)`` uint8 (or float in [0, 1]) -> float input, with coordinates."""
        if images.ndim != 4 or images.shape[1] != 3:
            raise ValueError(f"images must be (batch, 3, H, W), got shape {tuple(images.shape)}")
        if images.shape[2] != self.image_size or images.shape[3] != self.image_size:
            raise ValueError(
                f"the model was trained on {self.image_size}x{self.image_size} images, got "
                f"{images.shape[2]}x{images.shape[3]}"
            )
        x = images.float() / 255.0 if images.dtype == torch.uint8 else images.float()
        if self.coords:
            x = torch.cat([x, coordinate_channels(x.shape[0], self.image_size, x)], dim=1)
        return x

    def encode_images(self, images: Tensor) -> Tensor:
        """Per-frame image features: ``(B, image_dim)`` for concat; the stem's maps for FiLM."""
        x = self.prepare_images(images)
        maps = self.stem(x)
        if self.fusion == "film":
            return maps
        return self.readout(self.project(maps), x)

    def project(self, maps: Tensor) -> Tensor:
        """The stem's output -> flattened per-frame features (through the projection)."""
        return self.proj(maps).flatten(1)

    def readout(self, features: Tensor, images: Tensor | None = None) -> Tensor:
        """Flattened stem features -> the classifier's image features (with ``position_features``:
        the predicted positions appended; otherwise unchanged).

        Args:
            features: The flattened stem features.
            images: The prepared frames (:meth:`prepare_images`), needed by a model with a
                glimpse refiner: the appended positions are then the refined ones (with their
                gradient; :meth:`classify` detaches them with ``position_detach``).

        Raises:
            ValueError: A refiner and no ``images``.
        """
        if not self.position_features:
            return features
        positions = self.locate(features)
        if self.refiner is not None:
            if images is None:
                raise ValueError(
                    "this model refines its positions from the frames: readout "
                    "needs the prepared images"
                )
            refined = self.refiner(images, positions.detach()).to(features.dtype)
            return torch.cat([features, refined], 1)
        return torch.cat([features, positions.detach() if self.position_detach else positions], 1)

    def _classifier_view(self, image_features: Tensor) -> Tensor:
        """The image features as the classifier takes them: a refiner's positions detached
        with ``position_detach`` (so only the position losses train the refiner)."""
        if self.refiner is None or not self.position_detach or self.fusion == "film":
            return image_features
        n = self.config.positions.outputs
        return torch.cat([image_features[:, :-n], image_features[:, -n:].detach()], 1)

    def locate(self, features: Tensor) -> Tensor:
        """The position head on flattened stem features: ``(B, position_outputs)``."""
        if self.position_head is None:
            raise ValueError("this model has no position head (position_outputs=0)")
        return self.position_head(features)

    def predict_positions(self, image_features: Tensor) -> Tensor:
        """The auxiliary head: per-frame image features -> ``(B, position_outputs)`` (the coarse
        positions, before any refiner)."""
        if self.position_head is None:
            raise ValueError("this model has no position head (position_outputs=0)")
        if self.refiner is not None:
            return self.locate(image_features[:, : -self.config.positions.outputs])
        if self.position_features:
            n = self.config.positions.outputs
            if self.position_detach:  # the readout's copy carries no gradient: recompute
                return self.locate(image_features[:, :-n])
            return image_features[:, -n:]  # already computed by the readout
        return self.locate(image_features)

    def classifier_positions(self, image_features: Tensor) -> Tensor:
        """The positions the classifier reads: ``(B, position_outputs)``, refined where the
        model has a refiner (what ``--executor positions`` answers from)."""
        if self.position_features:
            return image_features[:, -self.config.positions.outputs :]
        return self.predict_positions(image_features)

    def encode_questions(self, tokens: Tensor) -> Tensor:
        """``(R, L)`` tokens -> ``(R, rnn_dim)`` question features (frame independent)."""
        return self.question(tokens)

    def classify(
        self, image_features: Tensor, question_features: Tensor, row_image: Tensor
    ) -> Tensor:
        """Logits ``(R, num_answers)`` of row r = question r on image ``row_image[r]``."""
        image_features = self._classifier_view(image_features)
        if self.fusion == "film":
            x = image_features[row_image]
            assert self.film is not None
            params = self.film(question_features).chunk(2 * len(self.film_blocks), dim=1)
            for i, block in enumerate(self.film_blocks):
                x = block(x, params[2 * i], params[2 * i + 1])
            flat = self.project(x)
            rows = torch.arange(flat.shape[0], device=flat.device)
            return self.classifier(question_features, flat, rows)
        if isinstance(self.classifier, RelationalHead):
            positions = image_features[:, -self.config.positions.outputs :]
            return self.classifier(question_features, positions, row_image)
        return self.classifier(question_features, image_features, row_image)

    def classify_grid(
        self,
        image_features: Tensor,
        question_features: Tensor,
        question_part: Tensor | None = None,
    ) -> Tensor:
        """Logits ``(B, Q, num_answers)`` of every question on every frame.

        Args:
            image_features: ``(B, ...)`` per-frame features (:meth:`encode_images`).
            question_features: ``(Q, rnn_dim)`` (:meth:`encode_questions`).
            question_part: The questions' half of the first classifier layer
                (``classifier.question_half(question_features)``, which a caller may have
                cached; with ``relational``, the parsed programs); computed when None. Unused
                with FiLM.
        """
        image_features = self._classifier_view(image_features)
        b, q = image_features.shape[0], question_features.shape[0]
        if self.fusion == "film":  # the image features depend on the question: B x Q rows
            rows = torch.arange(b, device=image_features.device).repeat_interleave(q)
            return self.classify(image_features, question_features.repeat(b, 1), rows).view(
                b, q, -1
            )
        c = self.classifier
        q_part = c.question_half(question_features) if question_part is None else question_part
        if isinstance(c, RelationalHead):
            positions = image_features[:, -self.config.positions.outputs :]
            return c.grid(q_part, c.image_half(positions))
        image_part = c.image_half(image_features).to(q_part.dtype)
        return c.output(c.combine(q_part[None, :, :], image_part[:, None, :]))

    def forward(self, images: Tensor, tokens: Tensor, row_image: Tensor | None = None) -> Tensor:
        """Logits ``(R, num_answers)``; ``row_image`` defaults to one row per image."""
        if row_image is None:
            row_image = torch.arange(images.shape[0], device=images.device)
        return self.classify(self.encode_images(images), self.encode_questions(tokens), row_image)

    def for_inference(
        self,
        *,
        device: str | torch.device | None = None,
        dtype: str = "float32",
        cache_size: int = 4096,
        frame_cache: int = 0,
    ) -> InferenceModel:
        """A frozen copy for answering: BatchNorm folded, caches (:class:`InferenceModel`).

        Args:
            device: Where it runs (default: where this model is).
            dtype: ``"float32"`` or ``"bfloat16"`` for the image branch.
            cache_size: Question encodings kept (least recently used first out).
            frame_cache: Frames whose image features are kept, by content (0: none).
        """
        return InferenceModel(
            self, device=device, dtype=dtype, cache_size=cache_size, frame_cache=frame_cache
        )


def build_model(**kwargs: Any) -> CnnLstm:
    """``CnnLstm(**kwargs)`` (the constructor arguments a checkpoint stores)."""
    return CnnLstm(**kwargs)


def count_parameters(model: nn.Module) -> int:
    """Trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
