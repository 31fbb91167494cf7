"""The CNN+LSTM VQA model (Johnson et al. 2017's baseline, image branch trained from pixels).

Defaults follow clevr-iep's ``CnnLstmModel`` (``iep/models/baselines.py``):

* question: ``Embedding(V, 300)`` -> ``LSTM(300, 256, 2 layers)``, the hidden state at the last
  non-``<NULL>`` token (``<END>``);
* image: there are no pretrained ResNet features here, so the image branch is trained from
  pixels: 4 x [conv 4x4 stride 2 pad 1, BatchNorm, ReLU] with 128 channels (64 -> 4 pixels),
  then clevr-iep's projection, a 1x1 conv to 512 + ReLU, flattened (512 x 4 x 4 = 8192);
* fusion: concatenation ``[question; image]`` -> MLP (hidden 1024, ReLU) -> logits.

The head has 2 logits (0 = no, 1 = yes) instead of clevr-iep's 6 (4 specials + no + yes, of
which only 2 are ever targets); the checkpoint keeps the answer vocabulary anyway.

Variants are constructor flags: ``coords`` appends two coordinate channels (x, y in [-1, 1]) to
the image input; ``fusion="film"`` lets the question modulate the last ``film_layers`` conv
blocks (FiLM: per-channel scale and shift after BatchNorm) -- the earlier blocks stay shared by
all questions of a frame; ``fusion="product"`` replaces the first classifier layer's sum
``W_q q + W_img image`` by the Hadamard product ``(W_q q + b_q) * (W_img image + b_img)``
(low-rank bilinear pooling, Kim et al. 2017), so the question can select image features
multiplicatively; ``image_head="keypoints"`` replaces the flattened feature map by a spatial
soft-argmax (Levine, Finn et al. 2016): ``cnn_layers`` 3x3 conv blocks (the first of stride 2,
the others stride 1) -> a 1x1 conv to ``keypoints`` heat maps -> per map, the softmax-weighted
mean (x, y) and the map's maximum, a ``3 * keypoints`` vector per frame. ``position_outputs``
adds a head on the per-frame image features predicting the objects' table positions, for
the auxiliary loss of ``ane train-vqa --aux-positions``: linear by default, an MLP with
``position_hidden`` hidden sizes. By default answering never uses it; with
``position_features`` the predicted positions are appended to the image features the
classifier sees (a supervised bottleneck: the answer still comes from pixels and the question
alone, end to end, but the network is told which intermediate quantity to compute).

Exactness-preserving speed-ups (results equal the plain computation up to float rounding):
each image is encoded once for all the questions asked about it (``row_image``); identical
token rows are encoded once; the LSTM runs only up to the longest question of the batch
(it is unidirectional, so padding after a question's last token never changes its state);
and the first classifier layer, a Linear on ``[q; image]``, is computed as
``W_q q + (W_img image)[row_image]``, so the large image half runs once per frame, not per row.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from torch import Tensor, nn

from vqa.vocab import NULL

FUSIONS: tuple[str, ...] = ("concat", "film", "product")
IMAGE_HEADS: tuple[str, ...] = ("flatten", "keypoints")
QUESTION_POOLS: tuple[str, ...] = ("last", "max")


class QuestionEncoder(nn.Module):
    """clevr-iep's ``LstmEncoder``: embedding -> LSTM, state at the last non-NULL token."""

    def __init__(
        self,
        vocab_size: int,
        wordvec_dim: int = 300,
        rnn_dim: int = 256,
        rnn_layers: int = 2,
        rnn_dropout: float = 0.0,
        null_idx: int = NULL,
        forget_bias: float = 0.0,
        pool: str = "last",
    ) -> None:
        super().__init__()
        if pool not in QUESTION_POOLS:
            raise ValueError(f"unknown question pooling {pool!r}; expected one of {QUESTION_POOLS}")
        self.null_idx = null_idx
        self.pool = pool
        self.embed = nn.Embedding(vocab_size, wordvec_dim)
        self.rnn = nn.LSTM(wordvec_dim, rnn_dim, rnn_layers, dropout=rnn_dropout, batch_first=True)
        if forget_bias:
            # PyTorch orders the gates (input, forget, cell, output); the gate sees the sum of
            # bias_ih and bias_hh, so each gets half.
            for name, bias in self.rnn.named_parameters():
                if name.startswith("bias"):
                    with torch.no_grad():
                        bias[rnn_dim : 2 * rnn_dim] = forget_bias / 2
        self.out_dim = rnn_dim

    def forward(self, tokens: Tensor) -> Tensor:
        """``(R, L)`` int64 tokens -> ``(R, rnn_dim)``; identical rows are encoded once."""
        if tokens.ndim != 2:
            raise ValueError(f"tokens must be (rows, length), got shape {tuple(tokens.shape)}")
        if tokens.shape[0] == 0:
            return tokens.new_zeros((0, self.out_dim), dtype=self.embed.weight.dtype)
        unique, inverse = torch.unique(tokens, dim=0, return_inverse=True)
        positions = torch.arange(unique.shape[1], device=unique.device)
        # The last non-NULL token of each row (index 0 for an all-NULL row).
        last = torch.where(unique != self.null_idx, positions, 0).amax(dim=1)
        width = int(last.max()) + 1
        hidden, _ = self.rnn(self.embed(unique[:, :width]))
        if self.pool == "last":
            states = hidden[torch.arange(unique.shape[0], device=unique.device), last]
        else:  # max over the outputs of the question's tokens (<START> .. <END>)
            valid = positions[:width] <= last[:, None]
            states = hidden.masked_fill(~valid[:, :, None], float("-inf")).amax(dim=1)
        return states[inverse]


def conv_block(in_ch: int, out_ch: int) -> nn.Sequential:
    """conv 4x4 stride 2 pad 1 -> BatchNorm -> ReLU (halves the size)."""
    return nn.Sequential(
        nn.Conv2d(in_ch, out_ch, 4, stride=2, padding=1),
        nn.BatchNorm2d(out_ch),
        nn.ReLU(inplace=True),
    )


class FiLMBlock(nn.Module):
    """conv 4x4 stride 2 -> BatchNorm (no affine) -> ``gamma * x + beta`` per row -> ReLU."""

    def __init__(self, in_ch: int, out_ch: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(in_ch, out_ch, 4, stride=2, padding=1)
        self.norm = nn.BatchNorm2d(out_ch, affine=False)

    def forward(self, x: Tensor, gamma: Tensor, beta: Tensor) -> Tensor:
        x = self.norm(self.conv(x))
        return torch.relu((1 + gamma[:, :, None, None]) * x + beta[:, :, None, None])


def _coordinate_channels(batch: int, size: int, like: Tensor) -> Tensor:
    ramp = torch.linspace(-1.0, 1.0, size, device=like.device, dtype=like.dtype)
    ys, xs = torch.meshgrid(ramp, ramp, indexing="ij")
    return torch.stack([xs, ys]).expand(batch, 2, size, size)


class KeypointEncoder(nn.Module):
    """Conv stack -> heat maps -> spatial soft-argmax: ``(B, C, H, W)`` -> ``(B, 3 * K)``.

    The features of map k are its softmax-weighted mean x and y (in [-1, 1], on the maps' grid)
    and its maximum; the softmax temperature is learned (initially 10).
    """

    def __init__(self, in_ch: int, channels: int, layers: int, keypoints: int) -> None:
        super().__init__()
        blocks: list[nn.Module] = []
        for i in range(layers):
            blocks += [nn.Conv2d(in_ch if i == 0 else channels, channels, 3,
                                 stride=2 if i == 0 else 1, padding=1),
                       nn.BatchNorm2d(channels), nn.ReLU(inplace=True)]  # fmt: skip
        self.convs = nn.Sequential(*blocks)
        self.heat = nn.Conv2d(channels, keypoints, 1)
        self.temperature = nn.Parameter(torch.tensor(10.0))
        self.out_dim = 3 * keypoints

    def forward(self, x: Tensor) -> Tensor:
        maps = self.heat(self.convs(x))  # (B, K, h, w)
        size = maps.shape[-1]
        flat = maps.flatten(2)
        weights = (flat * self.temperature).softmax(dim=-1)
        grid = _coordinate_channels(1, size, flat)[0].flatten(1)  # (2, h*w): x, y
        points = torch.einsum("bkp,cp->bkc", weights, grid).flatten(1)  # x0, y0, x1, y1, ...
        return torch.cat([points, flat.amax(dim=-1)], dim=1)


class CnnLstm(nn.Module):
    """CNN+LSTM yes/no VQA model.

    Args:
        vocab_size: Question vocabulary size (``<NULL>`` = 0).
        image_size: Square input resolution in pixels (a power of two >= 2**cnn_layers).
        wordvec_dim: Word embedding size (clevr-iep: 300).
        rnn_dim: LSTM hidden size (256).
        rnn_layers: LSTM layers (2).
        rnn_dropout: Dropout between LSTM layers (0).
        rnn_forget_bias: Initial forget-gate bias of the LSTM (0: PyTorch's default init).
        question_pool: ``"last"``: the top LSTM layer's output at the last non-NULL token
            (clevr-iep); ``"max"``: the element-wise max of its outputs over the question.
        image_head: ``"flatten"`` (the baseline: conv blocks, projection, flattened) or
            ``"keypoints"`` (spatial soft-argmax, see the module docstring).
        keypoints: Heat maps of the keypoint head (16).
        position_outputs: Outputs of the auxiliary position head (0: none; ``2 * objects``).
        position_hidden: Hidden sizes of the position head (empty: one Linear layer).
        position_features: Append the position head's outputs to the image features the
            classifier sees (needs ``position_outputs``).
        position_detach: With ``position_features``, append them without gradient, so only the
            auxiliary loss trains the position head.
        cnn_layers: Conv blocks (4: 64 -> 4 pixels with the flatten head).
        cnn_channels: Channels of each conv block (128).
        cnn_proj_dim: Channels of the 1x1 projection (512); 0 skips it.
        coords: Append x/y coordinate channels to the image input.
        fusion: ``"concat"`` (the baseline) or ``"film"``.
        film_layers: With ``fusion="film"``: how many of the last conv blocks the question
            modulates.
        fc_dims: Hidden sizes of the classifier MLP ((1024,)).
        classifier_dropout: Dropout before each hidden layer of the MLP (0).
        num_answers: Logits (2: no, yes).
    """

    def __init__(
        self,
        vocab_size: int,
        image_size: int = 64,
        wordvec_dim: int = 300,
        rnn_dim: int = 256,
        rnn_layers: int = 2,
        rnn_dropout: float = 0.0,
        rnn_forget_bias: float = 0.0,
        question_pool: str = "last",
        cnn_layers: int = 4,
        cnn_channels: int = 128,
        cnn_proj_dim: int = 512,
        image_head: str = "flatten",
        keypoints: int = 16,
        position_outputs: int = 0,
        position_hidden: Sequence[int] = (),
        position_features: bool = False,
        position_detach: bool = False,
        coords: bool = False,
        fusion: str = "concat",
        film_layers: int = 1,
        fc_dims: Sequence[int] = (1024,),
        classifier_dropout: float = 0.0,
        num_answers: int = 2,
    ) -> None:
        super().__init__()
        if fusion not in FUSIONS:
            raise ValueError(f"unknown fusion {fusion!r}; expected one of {FUSIONS}")
        if image_head not in IMAGE_HEADS:
            raise ValueError(f"unknown image head {image_head!r}; expected one of {IMAGE_HEADS}")
        if image_head == "flatten" and (image_size % (2**cnn_layers) or image_size < 2**cnn_layers):
            raise ValueError(f"image size {image_size} is not divisible by 2**{cnn_layers}")
        if image_head == "keypoints" and (fusion == "film" or image_size % 2 or keypoints < 1):
            raise ValueError("the keypoint head needs an even image size, keypoints >= 1 and "
                             "concat or product fusion")  # fmt: skip
        if fusion == "film" and not 1 <= film_layers <= cnn_layers:
            raise ValueError(f"film_layers must be in 1..{cnn_layers}, got {film_layers}")
        if position_outputs and fusion == "film":
            raise ValueError("the position head needs per-frame image features (not FiLM fusion)")
        if position_features and not position_outputs:
            raise ValueError("position_features needs a position head (position_outputs > 0)")
        self.kwargs: dict[str, Any] = {
            "vocab_size": int(vocab_size), "image_size": int(image_size),
            "wordvec_dim": int(wordvec_dim), "rnn_dim": int(rnn_dim),
            "rnn_layers": int(rnn_layers), "rnn_dropout": float(rnn_dropout),
            "rnn_forget_bias": float(rnn_forget_bias), "question_pool": question_pool,
            "cnn_layers": int(cnn_layers), "cnn_channels": int(cnn_channels),
            "cnn_proj_dim": int(cnn_proj_dim), "image_head": image_head,
            "keypoints": int(keypoints), "position_outputs": int(position_outputs),
            "position_hidden": [int(d) for d in position_hidden],
            "position_features": bool(position_features),
            "position_detach": bool(position_detach),
            "coords": bool(coords), "fusion": fusion,
            "film_layers": int(film_layers), "fc_dims": [int(d) for d in fc_dims],
            "classifier_dropout": float(classifier_dropout), "num_answers": int(num_answers),
        }  # fmt: skip
        self.image_size = image_size
        self.coords = coords
        self.fusion = fusion
        self.question = QuestionEncoder(
            vocab_size,
            wordvec_dim,
            rnn_dim,
            rnn_layers,
            rnn_dropout,
            forget_bias=rnn_forget_bias,
            pool=question_pool,
        )
        n_film = film_layers if fusion == "film" else 0
        in_ch = 3 + (2 if coords else 0)
        self.film_blocks = nn.ModuleList(
            FiLMBlock(in_ch if cnn_layers - n_film + i == 0 else cnn_channels, cnn_channels)
            for i in range(n_film)
        )
        self.film = nn.Linear(rnn_dim, 2 * cnn_channels * n_film) if n_film else None
        if self.film is not None:
            nn.init.zeros_(self.film.weight)  # start as the plain conv stack
            nn.init.zeros_(self.film.bias)
        if image_head == "keypoints":
            keypoint_encoder = KeypointEncoder(in_ch, cnn_channels, cnn_layers, keypoints)
            self.stem: nn.Module = keypoint_encoder
            self.proj: nn.Module = nn.Identity()
            self.image_dim = keypoint_encoder.out_dim
        else:
            self.stem = nn.Sequential(*(conv_block(in_ch if i == 0 else cnn_channels, cnn_channels)
                                        for i in range(cnn_layers - n_film)))  # fmt: skip
            self.proj = (nn.Sequential(nn.Conv2d(cnn_channels, cnn_proj_dim, 1),
                                       nn.ReLU(inplace=True))
                         if cnn_proj_dim else nn.Identity())  # fmt: skip
            spatial = image_size // 2**cnn_layers
            self.image_dim = (cnn_proj_dim or cnn_channels) * spatial * spatial
        self.position_features = bool(position_features)
        self.position_detach = bool(position_detach)
        # Modules are initialised in the order that the measured runs used (same seed, same
        # weights): with position features the head first, otherwise the classifier first.
        head = lambda: (position_head(features_dim, position_hidden, position_outputs)  # noqa: E731
                        if position_outputs else None)  # fmt: skip
        features_dim: int = self.image_dim  # read by head() (declared for the type checker)
        if position_features:
            self.position_head = head()
            self.image_dim += position_outputs
        self.classifier = FusionMLP(
            rnn_dim,
            self.image_dim,
            fc_dims,
            num_answers,
            classifier_dropout,
            product=fusion == "product",
        )
        if not position_features:
            self.position_head = head()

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
            x = torch.cat([x, _coordinate_channels(x.shape[0], self.image_size, x)], dim=1)
        return x

    def encode_images(self, images: Tensor) -> Tensor:
        """Per-frame image features: ``(B, image_dim)`` for concat; the stem's maps for FiLM."""
        x = self.stem(self.prepare_images(images))
        if self.fusion == "film":
            return x
        return self.readout(self.proj(x).flatten(1))

    def readout(self, features: Tensor) -> Tensor:
        """Flattened stem features -> the classifier's image features (with ``position_features``:
        the predicted positions appended; otherwise unchanged)."""
        if not self.position_features:
            return features
        assert self.position_head is not None
        positions = self.position_head(features)
        return torch.cat([features, positions.detach() if self.position_detach else positions], 1)

    def predict_positions(self, image_features: Tensor) -> Tensor:
        """The auxiliary head: per-frame image features -> ``(B, position_outputs)``."""
        if self.position_head is None:
            raise ValueError("this model has no position head (position_outputs=0)")
        if self.position_features:
            n = self.kwargs["position_outputs"]
            if self.position_detach:  # the readout's copy carries no gradient: recompute
                return self.position_head(image_features[:, :-n])
            return image_features[:, -n:]  # already computed by the readout
        return self.position_head(image_features)

    def encode_questions(self, tokens: Tensor) -> Tensor:
        """``(R, L)`` tokens -> ``(R, rnn_dim)`` question features (frame independent)."""
        return self.question(tokens)

    def classify(
        self, image_features: Tensor, question_features: Tensor, row_image: Tensor
    ) -> Tensor:
        """Logits ``(R, num_answers)`` of row r = question r on image ``row_image[r]``."""
        if self.fusion == "film":
            x = image_features[row_image]
            assert self.film is not None
            params = self.film(question_features).chunk(2 * len(self.film_blocks), dim=1)
            for i, block in enumerate(self.film_blocks):
                x = block(x, params[2 * i], params[2 * i + 1])
            flat = self.proj(x).flatten(1)
            rows = torch.arange(flat.shape[0], device=flat.device)
            return self.classifier(question_features, flat, rows)
        return self.classifier(question_features, image_features, row_image)

    def forward(self, images: Tensor, tokens: Tensor, row_image: Tensor | None = None) -> Tensor:
        """Logits ``(R, num_answers)``; ``row_image`` defaults to one row per image."""
        if row_image is None:
            row_image = torch.arange(images.shape[0], device=images.device)
        return self.classify(self.encode_images(images), self.encode_questions(tokens), row_image)


def position_head(in_dim: int, hidden: Sequence[int], outputs: int) -> nn.Module:
    """``Linear(in_dim, outputs)`` without hidden sizes, else an MLP with ReLU between layers."""
    if not hidden:
        return nn.Linear(in_dim, outputs)
    dims = [in_dim, *hidden]
    layers: list[nn.Module] = []
    for a, b in zip(dims, dims[1:], strict=False):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers, nn.Linear(dims[-1], outputs))


class FusionMLP(nn.Module):
    """``MLP([q; image])`` with the first layer split: ``W_q q + (W_img image)[row_image] + b``.

    Mathematically the Linear on the concatenation (initialised with its fan-in), but the image
    half is computed once per frame instead of once per row. With ``product`` the first layer is
    ``(W_q q + b_q) * (W_img image + b_img)[row_image]`` instead (each Linear with PyTorch's
    default init).
    """

    def __init__(
        self,
        q_dim: int,
        image_dim: int,
        fc_dims: Sequence[int],
        num_answers: int,
        dropout: float = 0.0,
        product: bool = False,
    ) -> None:
        super().__init__()
        dims = list(fc_dims)
        first = dims[0] if dims else num_answers
        self.product = product
        self.q_proj = nn.Linear(q_dim, first)
        self.image_proj = nn.Linear(image_dim, first, bias=product)
        if not product:
            bound = 1.0 / (q_dim + image_dim) ** 0.5  # nn.Linear's init, fan-in q_dim + image_dim
            for weight in (self.q_proj.weight, self.q_proj.bias, self.image_proj.weight):
                nn.init.uniform_(weight, -bound, bound)
        self.dropout = nn.Dropout(dropout) if dropout > 0 else nn.Identity()
        layers: list[nn.Module] = []
        for a, b in zip(dims, dims[1:] + [num_answers], strict=True):
            layers += [nn.ReLU(), self.dropout, nn.Linear(a, b)] if dims else []
        self.rest = nn.Sequential(*layers)

    def forward(self, q: Tensor, image: Tensor, row_image: Tensor) -> Tensor:
        q_part = self.q_proj(self.dropout(q))
        image_part = self.image_proj(self.dropout(image))[row_image]
        h = q_part * image_part if self.product else q_part + image_part
        return self.rest(h)


def build_model(**kwargs: Any) -> CnnLstm:
    """``CnnLstm(**kwargs)`` (the constructor arguments a checkpoint stores)."""
    return CnnLstm(**kwargs)


def count_parameters(model: nn.Module) -> int:
    """Trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
