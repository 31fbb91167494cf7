"""The question encoder: clevr-iep's ``LstmEncoder`` (embedding -> LSTM, one state per row)."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from vqa.model.config import QUESTION_POOLS, QuestionConfig
from vqa.vocab import NULL


class QuestionEncoder(nn.Module):
    """clevr-iep's ``LstmEncoder``: embedding -> LSTM, state at the last non-NULL token.

    Identical token rows are encoded once, and the LSTM runs only up to the longest question of
    the batch (it is unidirectional, so padding after a question's last token never changes its
    state).
    """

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

    @classmethod
    def from_config(cls, config: QuestionConfig) -> QuestionEncoder:
        """The encoder of ``config``."""
        return cls(
            config.vocab_size,
            config.wordvec_dim,
            config.rnn_dim,
            config.rnn_layers,
            config.rnn_dropout,
            forget_bias=config.forget_bias,
            pool=config.pool,
        )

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
