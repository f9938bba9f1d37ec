"""Minimum-Bayes-risk decoding by execution (docs/spec.md §5.11).

A weakly supervised parser's beam holds formulas that the training demonstrations could not
tell apart, and that differ in how they put the clauses together. Read as a posterior over
what the command means (``p(z | x)`` over the beam), the beam can say which candidate is the
safer reading: MBR picks, among the candidates, the ``z`` that maximises

    log p(z | x) + λ log Σ_z' p(z' | x) acc(z, z') + μ log Σ_z' p(z' | x) acc(z', z)

where ``acc(a, b)`` is the fraction of the oracle's shortest demonstrations of ``b``, on
``maps`` worlds sampled with the candidates' objects, whose traces ``a`` accepts. The first
sum is how likely a demonstration of what the command may mean satisfies ``z`` (what Exec
asks), the second how likely an execution of ``z`` satisfies what the command may mean (what
Plan asks). Only the command's candidates and random worlds are used, seeded by the sentence.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from dataclasses import dataclass

import torch

from ltl_torchrl.data.oracle import solve_batch
from ltl_torchrl.data.product import TransitionCache
from ltl_torchrl.envs.layout import sample_layout
from ltl_torchrl.ltl import Formula, accepts, ground
from ltl_torchrl.ltl.symbols import BASE_ATOMS


@dataclass(frozen=True)
class MBR:
    """The decoding's settings: sampled worlds per command, the weights λ (``cover``) and μ
    (``covered``), and the seed mixed with each sentence's."""

    maps: int = 32
    cover: float = 8.0
    covered: float = 0.0
    seed: int = 0

    def __post_init__(self):
        if self.maps < 1 or self.cover < 0 or self.covered < 0:
            raise ValueError(f"MBR needs maps >= 1 and weights >= 0, got {self}")


def acceptance(formulas: Sequence[Formula], maps: int, generator: torch.Generator,
               cache: TransitionCache | None = None) -> torch.Tensor:
    """``acc [K, K]``: ``acc[a, b]`` the fraction of the oracle's demonstrations of
    ``formulas[b]`` on ``maps`` sampled worlds (every object of the formulas placed) whose
    traces ``formulas[a]`` accepts; 0 where ``b`` has none."""
    atoms = frozenset().union(*(f.atoms() for f in formulas))
    need = torch.tensor([[a in atoms for a in BASE_ATOMS]] * maps)
    layout = sample_layout(maps, generator, required=need)
    grounded = [ground(f) for f in formulas]
    k = len(formulas)
    found = solve_batch([g for g in grounded for _ in range(maps)],
                        tuple(t.repeat(k, *[1] * (t.dim() - 1)) for t in layout), generator,
                        cache=cache)
    acc = torch.zeros(k, k)
    for b in range(k):
        traces = [s.trace for s in found[b * maps: (b + 1) * maps] if s is not None]
        for a in range(k):
            if traces:
                acc[a, b] = sum(accepts(grounded[a], t) for t in traces) / len(traces)
    return acc


def mbr_first(sentence: str, candidates: Sequence[tuple[Formula, float]], pool: int,
              mbr: MBR = MBR(), cache: TransitionCache | None = None
              ) -> list[tuple[Formula, float]]:
    """``candidates`` (``(formula, log p)``, best first) with the MBR choice among the first
    ``pool`` moved to the front, the others in their order."""
    pool = min(pool, len(candidates))
    if pool < 2 or mbr.cover == mbr.covered == 0:  # nothing to choose, or log p alone: the order
        return list(candidates)
    generator = torch.Generator().manual_seed(zlib.crc32(sentence.encode()) ^ mbr.seed)
    acc = acceptance([f for f, _ in candidates[:pool]], mbr.maps, generator, cache)
    p = torch.softmax(torch.tensor([s for _, s in candidates[:pool]]), 0)
    score = (p.clamp_min(1e-9).log() + mbr.cover * ((acc * p).sum(1) + 1e-3).log()
             + mbr.covered * ((acc.T * p).sum(1) + 1e-3).log())
    best = int(torch.argmax(score))  # the first of equals
    return [candidates[best], *(c for i, c in enumerate(candidates) if i != best)]
