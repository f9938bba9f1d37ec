"""Tensorised validity constraints for token-by-token decoding (one rule, many rows at once).

A *constraint* tells a decoder which tokens may come next in each of ``N`` rows decoded in
lock-step, and after the fact which tokens were allowed at every position of given sequences:

- ``start(n, device) -> state``; ``allowed(state) -> bool [N, V]``;
  ``advance(state, tokens [N]) -> state``;
- ``sequence_masks(targets [N, L]) -> bool [N, L, V]`` (teacher forcing: the mask that was in
  force before each target token).

Once a row has emitted EOS only PAD is allowed (so a masked log-softmax gives it log-prob 0 and
beam search keeps finished hypotheses unchanged).  Two constraints:

- :class:`FormulaMask` — post-order LTL tokens (``ltl.Vocabulary``): the operand-stack depth
  and the remaining length budget index ``Vocabulary.mask_table``; every sequence that follows
  it is one formula of at most ``max_len`` tokens, closed by EOS.
- :class:`FreeMask` — any token but PAD/BOS (the generator's words), EOS forced at ``max_len``.

:func:`random_formulas` draws formulas by picking a valid token uniformly at every step (the
*Random* baseline, and ``ParseEnv.rand_action``).

>>> import torch
>>> from ltl_torchrl.ltl import Vocabulary
>>> mask = FormulaMask(Vocabulary(), max_len=5)
>>> ids = random_formulas(mask, 3, torch.Generator().manual_seed(0))
>>> [len(Vocabulary().decode(row).rpn()) <= 5 for row in ids]
[True, True, True]
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor

from ltl_torchrl.ltl.tokens import BOS, EOS, PAD, Vocabulary


class MaskState(NamedTuple):
    """Per-row decoding state: operand-stack depth, tokens emitted, finished (all ``[N]``)."""

    depth: Tensor  # [N] int64
    t: Tensor  # [N] int64, formula tokens emitted so far (EOS/PAD not counted)
    done: Tensor  # [N] bool, EOS emitted

    def index(self, rows: Tensor) -> MaskState:
        """The states of ``rows`` (beam search reorders hypotheses)."""
        return MaskState(self.depth[rows], self.t[rows], self.done[rows])


class FormulaMask:
    """Valid continuations of post-order LTL prefixes within ``max_len`` formula tokens.

    Args:
        vocab: the formula vocabulary (its ``mask_table`` and ``depth_delta``).
        max_len: the length budget (formula tokens, EOS not counted); a decoder needs
            ``max_len + 1`` steps.
    """

    def __init__(self, vocab: Vocabulary, max_len: int, device: torch.device | str = "cpu"):
        if max_len < 1:
            raise ValueError(f"max_len must be >= 1, got {max_len}")
        self.vocab, self.max_len = vocab, int(max_len)
        self.table = torch.tensor(vocab.mask_table(self.max_len), device=device)  # [D+1, L+1, V]
        self.delta = torch.tensor(vocab.depth_delta, device=device)  # [V]
        self.is_formula = torch.tensor(vocab.kind > 0, device=device)  # [V] atom/operator
        self.pad_only = torch.zeros(len(vocab), dtype=torch.bool, device=device)
        self.pad_only[PAD] = True
        self.num_tokens = len(vocab)

    @property
    def max_steps(self) -> int:
        return self.max_len + 1

    def start(self, n: int, device: torch.device | str | None = None) -> MaskState:
        z = torch.zeros(n, dtype=torch.int64, device=device or self.table.device)
        return MaskState(z, z.clone(), torch.zeros(n, dtype=torch.bool, device=z.device))

    def _lookup(self, depth: Tensor, t: Tensor, done: Tensor) -> Tensor:
        d = depth.clamp(0, self.table.shape[0] - 1)
        r = (self.max_len - t).clamp(0, self.max_len)
        return torch.where(done[..., None], self.pad_only, self.table[d, r])

    def allowed(self, state: MaskState) -> Tensor:
        """``[N, V]`` bool: tokens that keep each row completable (PAD only once finished)."""
        return self._lookup(state.depth, state.t, state.done)

    def advance(self, state: MaskState, tokens: Tensor) -> MaskState:
        live = ~state.done
        return MaskState(
            state.depth + torch.where(live, self.delta[tokens], 0),
            state.t + (live & self.is_formula[tokens]).long(),
            state.done | (tokens == EOS),
        )

    def sequence_masks(self, targets: Tensor) -> Tensor:
        """``[N, L, V]``: the mask before each token of ``targets [N, L]`` (EOS then PAD)."""
        delta = self.delta[targets]  # [N, L]
        formula = self.is_formula[targets].long()
        eos = (targets == EOS).long()
        depth = delta.cumsum(1) - delta  # depth before each position
        t = formula.cumsum(1) - formula
        done = (eos.cumsum(1) - eos) > 0
        return self._lookup(depth, t, done)


class FreeMask:
    """Any token except PAD and BOS (sentence words); EOS is forced after ``max_len`` tokens."""

    def __init__(self, num_tokens: int, max_len: int, device: torch.device | str = "cpu"):
        self.num_tokens, self.max_len = int(num_tokens), int(max_len)
        self.base = torch.ones(num_tokens, dtype=torch.bool, device=device)
        self.base[[PAD, BOS]] = False
        self.eos_only = torch.zeros(num_tokens, dtype=torch.bool, device=device)
        self.eos_only[EOS] = True
        self.pad_only = torch.zeros(num_tokens, dtype=torch.bool, device=device)
        self.pad_only[PAD] = True

    @property
    def max_steps(self) -> int:
        return self.max_len + 1

    def start(self, n: int, device: torch.device | str | None = None) -> MaskState:
        z = torch.zeros(n, dtype=torch.int64, device=device or self.base.device)
        return MaskState(z, z.clone(), torch.zeros(n, dtype=torch.bool, device=z.device))

    def _lookup(self, t: Tensor, done: Tensor) -> Tensor:
        out = torch.where((t >= self.max_len)[..., None], self.eos_only, self.base)
        return torch.where(done[..., None], self.pad_only, out)

    def allowed(self, state: MaskState) -> Tensor:
        return self._lookup(state.t, state.done)

    def advance(self, state: MaskState, tokens: Tensor) -> MaskState:
        live = ~state.done & (tokens != EOS) & (tokens != PAD)
        return MaskState(state.depth, state.t + live.long(), state.done | (tokens == EOS))

    def sequence_masks(self, targets: Tensor) -> Tensor:
        eos = (targets == EOS).long()
        done = (eos.cumsum(1) - eos) > 0
        t = torch.arange(targets.shape[1], device=targets.device).expand_as(targets)
        return self._lookup(t, done)


def random_formulas(mask: FormulaMask, n: int, generator: torch.Generator | None = None
                    ) -> Tensor:
    """``[n, max_len + 1]`` int64 ids: at each step a valid token uniformly (EOS, then PAD)."""
    state = mask.start(n)
    out = torch.full((n, mask.max_steps), PAD, dtype=torch.int64)
    for s in range(mask.max_steps):
        allowed = mask.allowed(state)
        tok = torch.multinomial(allowed.float(), 1, generator=generator).squeeze(-1)
        out[:, s] = tok
        state = mask.advance(state, tok)
        if bool(state.done.all()):
            break
    return out
