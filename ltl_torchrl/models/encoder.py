"""The sentence encoder: word embeddings into a stacked bidirectional LSTM (paper §4)."""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor, nn
from torch.nn.utils.rnn import pack_padded_sequence, pad_packed_sequence


class Encoded(NamedTuple):
    """What the decoders attend to and start from (rows are sentences)."""

    memory: Tensor  # [N, T, M] per-word states (M = 2 * hidden when bidirectional)
    mask: Tensor  # [N, T] bool, True on real words
    final: Tensor  # [layers, N, M] last hidden state per layer, directions concatenated

    def repeat(self, k: int) -> Encoded:
        """Each row ``k`` times in a row (``[N] -> [N * k]``): K samples per command."""
        if k == 1:
            return self
        return Encoded(self.memory.repeat_interleave(k, 0), self.mask.repeat_interleave(k, 0),
                       self.final.repeat_interleave(k, 1))

    def index(self, rows: Tensor) -> Encoded:
        """The rows ``rows`` (``[N] -> [len(rows)]``, repeats allowed)."""
        return Encoded(self.memory[rows], self.mask[rows], self.final[:, rows])


class Encoder(nn.Module):
    """``tokens [N, T], lengths [N] -> Encoded``: embeddings, then an LSTM over the words.

    Args:
        vocab_size, emb_dim: the embedding table (``padding_idx`` 0).
        hidden: LSTM units per direction; ``layers`` stacked; ``bidirectional`` (paper: yes).
        dropout: between LSTM layers and on the embeddings.

    ``extra`` rows (a non-persistent buffer, empty until :meth:`extend`) follow the table:
    pretrained vectors of words met only at parse time, never trained nor saved.
    """

    def __init__(self, vocab_size: int, emb_dim: int = 50, hidden: int = 128, layers: int = 2,
                 dropout: float = 0.2, bidirectional: bool = True):
        super().__init__()
        self.embed = nn.Embedding(vocab_size, emb_dim, padding_idx=0)
        self.register_buffer("extra", torch.zeros(0, emb_dim), persistent=False)
        self.drop = nn.Dropout(dropout)
        self.rnn = nn.LSTM(emb_dim, hidden, layers, batch_first=True,
                           bidirectional=bidirectional, dropout=dropout if layers > 1 else 0.0)
        self.layers, self.directions = layers, 2 if bidirectional else 1
        self.output_dim = hidden * self.directions

    def extend(self, rows: Tensor) -> int:
        """Append ``rows [K, E]`` after the table; returns the id of the first."""
        first = self.embed.num_embeddings + len(self.extra)
        self.extra = torch.cat([self.extra, rows.to(self.extra)])
        return first

    def embed_tokens(self, tokens: Tensor) -> Tensor:
        """``[N, T, E]`` rows of the table, then of ``extra`` for ids past it."""
        if not len(self.extra):
            return self.embed(tokens)
        return nn.functional.embedding(tokens, torch.cat([self.embed.weight, self.extra]), 0)

    def forward(self, tokens: Tensor, lengths: Tensor) -> Encoded:
        n, t = tokens.shape
        lengths = lengths.clamp(1, t)
        x = self.drop(self.embed_tokens(tokens))  # [N, T, E]
        packed = pack_padded_sequence(x, lengths.cpu(), batch_first=True, enforce_sorted=False)
        out, (h, _) = self.rnn(packed)
        memory, _ = pad_packed_sequence(out, batch_first=True, total_length=t)  # [N, T, M]
        h = h.view(self.layers, self.directions, n, -1)  # [layers, dirs, N, H]
        final = torch.cat(h.unbind(1), -1)  # [layers, N, dirs * H]
        mask = torch.arange(t, device=tokens.device)[None] < lengths[:, None].to(tokens.device)
        return Encoded(memory, mask, final)
