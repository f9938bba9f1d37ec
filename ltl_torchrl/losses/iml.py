"""Iterative maximum likelihood (IML, docs/spec.md §5.8): a per-command memory of pseudo-gold
formulas.

Each exploration round samples ``K`` formulas per command; every formula with a positive
reward (its grounding accepts all the command's demonstrations) enters that command's
memory, which keeps the ``keep`` best-ranked ones seen so far (MAPO-style: a verified formula
is never forgotten for a worse one) and trains on the ``size`` best. The rank is the reward,
or a ``score`` function of it (the describer's ``log R + λ log p(x | z)``,
``train.parser.weak``), which :meth:`PseudoGold.rescore` applies again as its model changes.
Training maximises their likelihood with :class:`~ltl_torchrl.losses.SupervisedLoss` on the
weighted rows of :meth:`PseudoGold.replay_buffer` (``J = J_IML + α J_GEN``). Weightings
(``weighting``):

- ``"uniform"`` — β = 0 meritocratic weighting (Guu et al. 2017): the command's weight 1
  split equally over its ``size`` best formulas;
- ``"reward"`` — split in proportion to the rewards;
- ``"best"`` — the best-ranked formula only (classic IML's single pseudo-gold);
- ``"marginal"`` — uniform weights, trained by marginal likelihood
  (``SupervisedLoss(marginal=True)``): among formulas the reward ties, the parser keeps the
  ones its other commands support.

:func:`edit_round` adds a local search to the sampling: the one-edit neighbours of each
command's best formula (``ltl.neighbours``) that accept its demonstrations, the ``top`` best
by the reward's cheap factors and a prior (the describer's ``log p(x | z)``, or none), are
rewarded and offered to the memory: a remembered ``house | (house | house)`` reaches
``house | (flag | house)``, which sampling from a parser settled on three slots rarely writes.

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

import math
from collections.abc import Callable, Sequence, Set

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
from torchrl.objectives import LossModule

from ltl_torchrl.envs.parse_env import FormulaRewards
from ltl_torchrl.ltl import Formula, Vocabulary, parse
from ltl_torchrl.models.describer import Describer

WEIGHTINGS = ("uniform", "reward", "best", "marginal")
#: ``score(commands, formulas, rewards) -> one rank per pair`` (higher is better)
Score = Callable[[list[int], list[Formula], list[float]], Sequence[float] | torch.Tensor]
#: ``prior(commands, formulas) -> one value per pair`` (higher is tried first)
Prior = Callable[[list[int], list[Formula]], torch.Tensor]


class PseudoGold:
    """``command -> {formula: (reward, score)}``: the ``keep`` best formulas of positive reward
    each (``keep`` defaults to ``size``) by ``keep_by`` (``"score"``, or ``"reward"``: a score
    then orders the memory without deciding what it keeps); the ``size`` best-scored are the
    pseudo-gold."""

    def __init__(self, size: int = 4, keep: int | None = None, keep_by: str = "score"):
        keep = size if keep is None else keep
        if size < 1 or keep < size:
            raise ValueError(f"the pseudo-gold memory needs 1 <= size <= keep, got size={size}, "
                             f"keep={keep}")
        if keep_by not in ("score", "reward"):
            raise ValueError(f"keep_by must be score or reward, got {keep_by!r}")
        self.size, self.keep, self.keep_by = size, keep, keep_by
        self.memory: dict[int, dict[Formula, tuple[float, float]]] = {}

    def __len__(self) -> int:
        """Commands with at least one pseudo-gold formula."""
        return len(self.memory)

    def coverage(self, num_commands: int) -> float:
        return len(self.memory) / max(num_commands, 1)

    def update(self, commands: Sequence[int], formulas: Sequence[Formula | None],
               rewards: Sequence[float] | torch.Tensor, score: Score | None = None,
               ties: bool = False) -> int:
        """Add the positive-reward pairs, ranked by ``score(commands, formulas, rewards)``
        (default: the rewards), which sees only the distinct pairs not remembered yet;
        returns how many entered a memory. A full memory kept by reward admits a tie first
        come, first kept; with ``ties`` the better-scored of two tied formulas stays."""
        rewards = torch.as_tensor(rewards, dtype=torch.float32).reshape(-1).tolist()
        new: dict[tuple[int, Formula], float] = {}
        for c, f, r in zip(commands, formulas, rewards, strict=True):
            if f is not None and r > 0 and f not in self.memory.get(int(c), {}):
                new.setdefault((int(c), f), r)
        if not new:
            return 0
        cs, fs, rs = [c for c, _ in new], [f for _, f in new], list(new.values())
        scores = rs if score is None else [float(x) for x in score(cs, fs, rs)]
        by = 1 if self.keep_by == "score" else 0  # the slot of (reward, score) that keeps
        key = (lambda v: v) if ties and by == 0 else (lambda v: v[by])
        added = 0
        for c, f, r, s in zip(cs, fs, rs, scores, strict=True):
            slot = self.memory.setdefault(c, {})
            if len(slot) < self.keep:
                slot[f] = (r, s)
                added += 1
                continue
            worst = min(slot, key=lambda g: key(slot[g]))
            if key((r, s)) > key(slot[worst]):
                del slot[worst]
                slot[f] = (r, s)
                added += 1
        return added

    def rescore(self, score: Score) -> None:
        """Rank every remembered formula again by ``score(commands, formulas, rewards)``."""
        items = [(c, f, r) for c in sorted(self.memory) for f, (r, _) in self.memory[c].items()]
        if not items:
            return
        new = score(*map(list, zip(*items, strict=True)))
        for (c, f, r), s in zip(items, new, strict=True):
            self.memory[c][f] = (r, float(s))

    def formulas(self, command: int, limit: int | None = None) -> list[tuple[Formula, float]]:
        """The command's remembered ``(formula, reward)``, best-scored first (the ``limit``
        best)."""
        ranked = sorted(self.memory.get(command, {}).items(),
                        key=lambda fr: (-fr[1][1], -fr[1][0], str(fr[0])))
        return [(f, r) for f, (r, _) in ranked[:limit]]

    def tied(self, command: int, rtol: float = 1e-6) -> list[Formula]:
        """The command's remembered formulas whose reward ties its best (within ``rtol``)."""
        slot = self.memory.get(command, {})
        top = max((r for r, _ in slot.values()), default=0.0)
        return [f for f, (r, _) in slot.items() if r >= top * (1 - rtol)]

    def rows(self, weighting: str = "uniform") -> list[tuple[int, Formula, float]]:
        """``(command, formula, weight)`` training rows from each command's ``size`` best;
        each command's weights sum to 1."""
        if weighting not in WEIGHTINGS:
            raise ValueError(f"weighting={weighting!r} is not one of {', '.join(WEIGHTINGS)}")
        out = []
        for c in sorted(self.memory):
            items = self.formulas(c, 1 if weighting == "best" else self.size)
            total = sum(r for _, r in items)
            for f, r in items:
                w = r / total if weighting == "reward" else 1.0 / len(items)
                out.append((c, f, w))
        return out

    def replay_buffer(self, tokens: torch.Tensor, lengths: torch.Tensor, vocab: Vocabulary,
                      max_len: int, batch_size: int, weighting: str = "uniform",
                      extra: Sequence[tuple[int, Formula]] = (), skip: Set[int] = frozenset()
                      ) -> ReplayBuffer | None:
        """A TorchRL replay buffer with one row per remembered command (sampled without
        replacement): ``tokens``, ``length``, ``command``, ``target [size, max_len + 1]`` and
        ``weight [size]`` (unused slots repeat the best formula with weight 0). ``extra`` adds
        ``(row of tokens, formula)`` pairs of weight 1 (recombined commands), ``skip`` leaves
        those commands out. ``None`` when no row is left."""
        rows = [r for r in self.rows(weighting) if r[0] not in skip]
        rows += [(c, f, 1.0) for c, f in extra]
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
        return {"size": self.size, "keep": self.keep,
                "memory": {c: [[str(f), r, s] for f, (r, s) in self.memory[c].items()]
                           for c in self.memory}}

    def load_state_dict(self, state: dict) -> None:
        self.size = int(state["size"])
        self.keep = int(state.get("keep", self.size))
        self.memory = {int(c): {parse(e[0]): (float(e[1]), float(e[-1])) for e in items}
                       for c, items in state["memory"].items()}


def edit_round(memory: PseudoGold, edit: Callable[[Formula], list[Formula]],
               rewards: FormulaRewards, prior: Prior | None, top: int,
               score: Score | None = None) -> dict[str, float]:
    """One round of local search around the memory (module doc): for each remembered command,
    the neighbours ``edit(best)`` of its best formula that are not remembered and that the
    reward does not zero (``rewards.factor``: acceptance, the early and size factors; cheap),
    the ``top`` best by ``log factor + prior`` (``prior`` may be ``None``), are rewarded by
    ``rewards`` and offered to ``memory.update`` with ``score``. Returns counts for the logs:
    accepted neighbours, rewarded, entered."""
    cs: list[int] = []
    fs: list[Formula] = []
    rank: list[float] = []
    for c in sorted(memory.memory):
        known = memory.memory[c]
        for g in edit(memory.formulas(c, 1)[0][0]):
            if g not in known and (factor := rewards.factor(c, g)) > 0:
                cs.append(c)
                fs.append(g)
                rank.append(math.log(factor))
    counts = {"edit_accepted": float(len(fs)), "edit_rewarded": 0.0, "edit_added": 0.0}
    if not fs:
        return counts
    if prior is not None:
        rank = [r + p for r, p in zip(rank, prior(cs, fs).tolist(), strict=True)]
    by_command: dict[int, list[int]] = {}
    for i, c in enumerate(cs):
        by_command.setdefault(c, []).append(i)
    pick = [i for rows in by_command.values()
            for i in sorted(rows, key=lambda j: -rank[j])[:top]]
    pc, pf = [cs[i] for i in pick], [fs[i] for i in pick]
    counts["edit_rewarded"] = float(len(pick))
    counts["edit_added"] = float(memory.update(pc, pf, rewards(pc, pf), score))
    return counts


class DescriberLoss(LossModule):
    """``loss_describer = -Σ_{b,m} w_bm log p(x_b | z_bm) / Σ w``: the describer fitted to the
    pseudo-gold rows of :meth:`PseudoGold.replay_buffer` (``tokens``, ``target [B, M, L]``,
    ``weight [B, M]``), the parser's own formulas, never a true one."""

    def __init__(self, describer: Describer):
        super().__init__()
        self.describer = describer

    def forward(self, td: TensorDictBase) -> TensorDict:
        target, weight = td["target"], td["weight"]
        m = target.shape[1]
        words = td["tokens"].repeat_interleave(m, 0)
        logp = self.describer.log_prob(target.reshape(-1, target.shape[-1]), words)
        w = weight.reshape(-1)
        loss = -(w * logp).sum() / w.sum().clamp_min(1e-12)
        return TensorDict(loss_describer=loss, describer_nll=loss.detach())
