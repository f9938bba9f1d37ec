"""Maximum likelihood for the parser, and the generator's reconstruction loss (``J_GEN``).

- :class:`SupervisedLoss`: ``J_SUP = -1/B Σ_b log p(z_b | x_b)`` on the true formulas
  (teacher forcing through the masked decoder), plus ``α · J_GEN`` when ``gen_coeff > 0``;
  with a ``weight`` entry, ``-Σ_b w_b log p(z_b | x_b) / Σ_b w_b`` (IML on pseudo-gold
  formulas, ``losses.iml``), or with ``marginal=True`` the marginal likelihood of each
  sentence's weighted set, ``-1/B Σ_b log Σ_m w_bm p(z_bm | x_b)``.
- :class:`GeneratorLoss`: ``J_GEN = -1/B Σ_b log p(x_b | x_b)`` alone, to add to any other
  objective (REINFORCE: ``J_RL + α J_GEN``; IML: ``J_IML + J_GEN``).

Both are TorchRL ``LossModule``\\ s: ``forward(td)`` returns a tensordict of ``loss_*`` entries
(their sum is the objective) and detached diagnostics. Input keys (``set_keys`` renames them):
``tokens [B, T]``, ``length [B]`` (word ids ending in EOS) and, for the supervised loss,
``target [B, L]`` (post-order formula ids, EOS then PAD) — or ``[B, M, L]``, ``M`` formulas
per sentence (encoder and generator run once per sentence), with ``weight [B, M]``.

>>> import torch
>>> from tensordict import TensorDict
>>> from ltl_torchrl.ltl import parse
>>> from ltl_torchrl.models import Parser, ParserConfig, WordVocab
>>> p = Parser(WordVocab.build(["get the apple"]), ParserConfig(glove=False))
>>> tokens, length = p.tokenize(["get the apple"])
>>> target = torch.tensor([p.formulas.encode(parse("F apple"))])
>>> loss = SupervisedLoss(p, gen_coeff=0.1)
>>> out = loss(TensorDict(tokens=tokens, length=length, target=target, batch_size=[1]))
>>> sorted(k for k in out.keys() if k.startswith("loss_"))
['loss_gen', 'loss_parser']
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.utils import NestedKey
from torchrl.objectives import LossModule

from ltl_torchrl.models.parser import Parser


class GeneratorLoss(LossModule):
    """``loss_gen = gen_coeff · mean_b -log p(x_b | x_b)`` (the generator decoder)."""

    @dataclass
    class _AcceptedKeys:
        tokens: NestedKey = "tokens"
        length: NestedKey = "length"

    default_keys = _AcceptedKeys
    out_keys = ["loss_gen"]

    def __init__(self, parser: Parser, gen_coeff: float = 1.0):
        super().__init__()
        self.parser, self.gen_coeff = parser, float(gen_coeff)
        self._tensor_keys = self._AcceptedKeys()

    @property
    def in_keys(self):
        return [self.tensor_keys.tokens, self.tensor_keys.length]

    def _encode(self, td: TensorDictBase):
        return self.parser.encode(td.get(self.tensor_keys.tokens), td.get(self.tensor_keys.length))

    def gen_loss(self, enc, tokens: torch.Tensor) -> torch.Tensor:
        return self.gen_coeff * self.parser.sentence_nll(enc, tokens).mean()

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        enc = self._encode(td)
        return TensorDict(loss_gen=self.gen_loss(enc, td.get(self.tensor_keys.tokens)))


class SupervisedLoss(GeneratorLoss):
    """``loss_parser = mean_b -log p(z_b | x_b)`` (+ ``loss_gen`` when ``gen_coeff > 0``).

    Args:
        parser: the model.
        gen_coeff: weight α of ``J_GEN`` (0 disables the generator term).
        max_len: the decoding budget the targets are scored under (default the parser's);
            a target longer than it has probability 0 and raises.
        marginal: with ``target [B, M, L]``, maximise ``log Σ_m w_m p(z_m | x)`` (MML: the
            gradient weights each formula by its posterior within the set, so the model may
            settle on the formulas its other sentences support) instead of ``Σ_m w_m log p``.
    """

    @dataclass
    class _AcceptedKeys:
        tokens: NestedKey = "tokens"
        length: NestedKey = "length"
        target: NestedKey = "target"
        weight: NestedKey = "weight"  # optional

    default_keys = _AcceptedKeys
    out_keys = ["loss_parser", "loss_gen"]

    def __init__(self, parser: Parser, gen_coeff: float = 0.0, max_len: int | None = None,
                 marginal: bool = False):
        super().__init__(parser, gen_coeff)
        self.max_len, self.marginal = max_len, marginal
        self._tensor_keys = self._AcceptedKeys()

    @property
    def in_keys(self):
        return [self.tensor_keys.tokens, self.tensor_keys.length, self.tensor_keys.target]

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        enc = self._encode(td)
        target = td.get(self.tensor_keys.target)
        if target.dim() == 3:  # [B, M, L]: M formulas per sentence, the sentence encoded once
            m = target.shape[1]
            logp = self.parser.formula_log_prob(enc.repeat(m), target.reshape(-1, target.shape[-1]),
                                                self.max_len).reshape(-1, m)
        else:
            logp = self.parser.formula_log_prob(enc, target, self.max_len)
        if not bool(torch.isfinite(logp).all()):
            raise ValueError("a target formula is not valid under the decoding mask "
                             f"(longer than max_len={self.max_len or self.parser.config.max_len}?)")
        weight = td.get(self.tensor_keys.weight, None)
        if weight is None:
            loss = -logp.mean()
        elif self.marginal and logp.dim() == 2:
            w = weight / weight.sum(-1, keepdim=True).clamp_min(1e-12)
            loss = -torch.logsumexp(logp + w.log(), dim=-1).mean()
        else:
            loss = -(weight * logp).sum() / weight.sum().clamp_min(1e-12)
        out = TensorDict(loss_parser=loss, nll=-logp.detach().mean())
        if self.gen_coeff > 0 and self.parser.generator is not None:
            out["loss_gen"] = self.gen_loss(enc, td.get(self.tensor_keys.tokens))
        return out
