"""``p(sentence | formula)``: a describer that reads a formula and writes its command (beyond
the paper).

Weak supervision accepts many formulas per command (``F tree``, ``G tree`` and ``tree | pear``
all explain a walk to the tree); the describer ranks them by how well they explain the
*words*, the generative ranker of Cheng & Lapata (2018, "Weakly-supervised neural semantic
parsing with a generative ranker"). It is trained on the parser's own pseudo-gold pairs
(``losses.iml``), so it never sees a true formula, and it learns which words each atom and
operator goes with: a formula that leaves out an object the command names explains that word
badly. An :class:`~.encoder.Encoder` over post-order formula ids (BOS-free, EOS-terminated)
feeds an :class:`~.decoder.AttnDecoder` over the command's words.

>>> import torch
>>> from ltl_torchrl.ltl import Vocabulary, parse
>>> from ltl_torchrl.models.vocab import WordVocab
>>> words, formulas = WordVocab.build(["get the apple"]), Vocabulary()
>>> d = Describer(len(formulas), len(words))
>>> z = torch.tensor([formulas.encode(parse("F apple"))])
>>> x, n = words.encode_batch(["get the apple"])
>>> d.log_prob(z, x).shape
torch.Size([1])
"""

from __future__ import annotations

from torch import Tensor, nn

from ltl_torchrl.envs.formula_mask import FreeMask
from ltl_torchrl.ltl.tokens import PAD
from ltl_torchrl.models.decoder import AttnDecoder
from ltl_torchrl.models.encoder import Encoder


class Describer(nn.Module):
    """Formula reader (embeddings + 1-layer BiLSTM) and word decoder with attention."""

    def __init__(self, formula_vocab: int, word_vocab: int, emb_dim: int = 32,
                 hidden: int = 64, dropout: float = 0.2):
        super().__init__()
        self.encoder = Encoder(formula_vocab, emb_dim, hidden, layers=1, dropout=dropout)
        self.decoder = AttnDecoder(word_vocab, self.encoder.output_dim, emb_dim, 2 * hidden,
                                   layers=1, dropout=dropout, attn_dim=hidden)
        self.word_vocab = word_vocab

    def log_prob(self, formulas: Tensor, words: Tensor) -> Tensor:
        """``[N]`` ``log p(x | z)`` of ``words [N, T]`` (ids ending in EOS, then PAD) given
        ``formulas [N, L]`` (post-order ids ending in EOS, then PAD)."""
        enc = self.encoder(formulas, (formulas != PAD).sum(-1))
        free = FreeMask(self.word_vocab, words.shape[1], device=words.device)
        return self.decoder.log_probs(enc, words, free).sum(-1)
