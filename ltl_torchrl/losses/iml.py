"""Iterative maximum likelihood (IML, SPEC §5): a per-command memory of pseudo-gold formulas.

Each exploration round samples ``K`` formulas per command; every formula with a positive
reward (its grounding accepts all the command's demonstrations) enters that command's
memory, which keeps the ``size`` best-rewarded ones seen so far (MAPO-style: a verified
formula is never forgotten for a worse one). Training maximises their likelihood with
:class:`~ltl_torchrl.losses.SupervisedLoss` on the weighted rows of
:meth:`PseudoGold.replay_buffer` (``J = J_IML + α J_GEN``). Weightings (``weighting``):

- ``"uniform"`` — β = 0 meritocratic weighting (Guu et al. 2017): the command's weight 1
  split equally over its remembered formulas;
- ``"reward"`` — split in proportion to the rewards;
- ``"best"`` — the best-rewarded formula only (classic IML's single pseudo-gold).

>>> from ltl_torchrl.ltl import parse
>>> m = PseudoGold(size=2)
>>> fs = [parse("F apple"), parse("G apple"), parse("F pear"), parse("flag")]
>>> m.update([0, 0, 0, 1], fs, [0.5, 0.75, 0.625, 0.0])  # entered: F apple, G apple, F pear
3
>>> [(str(f), r) for f, r in m.formulas(0)]
[('G apple', 0.75), ('F pear', 0.625)]
>>> len(m), m.coverage(2)
(1, 0.5)
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement

from ltl_torchrl.ltl import Formula, Vocabulary, parse

WEIGHTINGS = ("uniform", "reward", "best")


class PseudoGold:
    """``command -> {formula: reward}``, the ``size`` best rewarded (> 0) formulas each."""

    def __init__(self, size: int = 4):
        if size < 1:
            raise ValueError(f"the pseudo-gold memory needs size >= 1, got {size}")
        self.size = size
        self.memory: dict[int, dict[Formula, float]] = {}

    def __len__(self) -> int:
        """Commands with at least one pseudo-gold formula."""
        return len(self.memory)

    def coverage(self, num_commands: int) -> float:
        return len(self.memory) / max(num_commands, 1)

    def update(self, commands: Sequence[int], formulas: Sequence[Formula | None],
               rewards: Sequence[float] | torch.Tensor) -> int:
        """Add the positive-reward pairs; returns how many entered a memory."""
        added = 0
        rewards = torch.as_tensor(rewards, dtype=torch.float32).reshape(-1).tolist()
        for c, f, r in zip(commands, formulas, rewards, strict=True):
            if f is None or r <= 0:
                continue
            slot = self.memory.setdefault(int(c), {})
            if f in slot:
                continue
            if len(slot) < self.size:
                slot[f] = r
                added += 1
                continue
            worst = min(slot, key=slot.__getitem__)
            if r > slot[worst]:
                del slot[worst]
                slot[f] = r
                added += 1
        return added

    def formulas(self, command: int) -> list[tuple[Formula, float]]:
        """The command's remembered formulas, best first."""
        return sorted(self.memory.get(command, {}).items(), key=lambda fr: (-fr[1], str(fr[0])))

    def rows(self, weighting: str = "uniform") -> list[tuple[int, Formula, float]]:
        """``(command, formula, weight)`` training rows; each command's weights sum to 1."""
        if weighting not in WEIGHTINGS:
            raise ValueError(f"weighting={weighting!r} is not one of {', '.join(WEIGHTINGS)}")
        out = []
        for c in sorted(self.memory):
            items = self.formulas(c)
            if weighting == "best":
                items = items[:1]
            total = sum(r for _, r in items)
            for f, r in items:
                w = r / total if weighting == "reward" else 1.0 / len(items)
                out.append((c, f, w))
        return out

    def replay_buffer(self, tokens: torch.Tensor, lengths: torch.Tensor, vocab: Vocabulary,
                      max_len: int, batch_size: int, weighting: str = "uniform"
                      ) -> ReplayBuffer | None:
        """A TorchRL replay buffer with one row per remembered command (sampled without
        replacement): ``tokens``, ``length``, ``command``, ``target [size, max_len + 1]`` and
        ``weight [size]`` (unused slots repeat the best formula with weight 0).
        ``None`` while the memory is empty."""
        rows = self.rows(weighting)
        if not rows:
            return None
        commands = sorted({c for c, _, _ in rows})
        slot = {c: i for i, c in enumerate(commands)}
        ids = vocab.encode_batch([f for _, f, _ in rows], max_len + 1)
        target = torch.zeros(len(commands), self.size, max_len + 1, dtype=torch.int64)
        weight = torch.zeros(len(commands), self.size)
        fill = [0] * len(commands)
        for (c, _, w), row in zip(rows, ids, strict=True):
            i = slot[c]
            target[i, fill[i]] = torch.as_tensor(row)
            weight[i, fill[i]] = w
            fill[i] += 1
        for i, n in enumerate(fill):
            target[i, n:] = target[i, 0]
        index = torch.tensor(commands)
        data = TensorDict(tokens=tokens[index], length=lengths[index], target=target,
                          weight=weight, command=index, batch_size=[len(commands)])
        rb = ReplayBuffer(storage=LazyTensorStorage(len(commands)),
                          sampler=SamplerWithoutReplacement(), batch_size=batch_size)
        rb.extend(data)
        return rb

    def state_dict(self) -> dict:
        return {"size": self.size, "memory": {c: [[str(f), r] for f, r in self.formulas(c)]
                                              for c in self.memory}}

    def load_state_dict(self, state: dict) -> None:
        self.size = int(state["size"])
        self.memory = {int(c): {parse(f): float(r) for f, r in items}
                       for c, items in state["memory"].items()}
