"""Demonstrator models as weak-supervision rewards: how well does ``z`` *explain* the demos?

The paper's reward asks a learned planner how likely the demonstrated actions are under ``z``.
The scorers here replace that planner by an exact model of the demonstrator
(``docs/spec.md`` "Weak supervision"), computed by the oracle's search in the known world:

- :class:`RationalScorer` — the demonstrator takes, at every step, one of the shortest first
  actions towards satisfying ``z`` (exactly how ``data.oracle`` made the demonstrations),
  uniformly, and anything else with probability ``ε``:
  ``p(a_t | s_t, z) = (1 - ε) 1[a_t ∈ A*_t] / |A*_t| + ε / 5`` (``ε / 5`` when ``A*_t`` is
  empty: ``z`` already holds, so a rational demonstrator would have stopped).
- :class:`MaxEntScorer` — the maximum-entropy demonstrator of Vazquez-Chanlatte et al. (2018):
  every episode that satisfies ``z`` (ends at its first acceptance) within the horizon is
  equally likely, ``p(ξ | z) = (1 - ε) 1[ξ is a z-episode] / N_z + ε 5^-|ξ|``. The count
  ``N_z`` (:func:`count_episodes`, dynamic programming over world × automaton states) is the
  size principle: ``F a | F b`` has more episodes than ``F a`` and explains a walk to ``a``
  less well.

Both return, per (command, formula) pair, ``exp`` of the mean log-likelihood per demonstrated
step over the command's demonstrations — in ``(0, 1]`` like the paper's reward, and a monotone
function of the total likelihood among the formulas of one command (their demonstrations are
the same). They are ``FormulaRewards`` scorers: acceptance, caching and priors stay there.

>>> from ltl_torchrl.envs import Map
>>> from ltl_torchrl.ltl import parse
>>> m = Map(agent=(3, 3), facing="down", objects={"apple": (1, 3), "tree": (5, 5)})
>>> demo = [(m, ["up", "use"])]
>>> r = RationalScorer([demo], epsilon=0.01)
>>> [round(x, 3) for x in r([0, 0], [parse("F apple"), parse("F apple | F tree")]).tolist()]
[0.992, 0.574]
>>> r([0], [parse("F pear")]).item() < 0.01  # no pear here: no step is explained
True
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import Tensor

from ltl_torchrl.data.oracle import N_ACTIONS, optimal_actions, state_key, take_rows
from ltl_torchrl.data.product import TransitionCache, letter_codes, step_codes
from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.maps import Map, maps_to_layout
from ltl_torchrl.ltl import ACTIONS, Formula, ground

DEMONSTRATORS = ("rational", "maxent")


class _DemoScorer:
    """The shared part: per-pair rows of demonstrations, chunked, reduced per pair."""

    def __init__(self, demos: Sequence[Sequence], epsilon: float, max_rows: int):
        if not 0 < epsilon < 1:
            raise ValueError(f"epsilon must be in (0, 1), got {epsilon}")
        self.epsilon, self.max_rows = epsilon, max_rows
        self.demos = [[_pair(d) for d in ds] for ds in demos]
        self.cache = TransitionCache()

    def __call__(self, commands: Sequence[int], formulas: Sequence[Formula]) -> Tensor:
        """``[N]`` ``exp(mean log p(a_t | ...))`` over each pair's demonstrated steps."""
        rows = [(i, ground(f), m, a) for i, (c, f) in enumerate(zip(commands, formulas,
                                                                     strict=True))
                for m, a in self.demos[int(c)]]
        logp = torch.zeros(len(formulas), dtype=torch.float64)
        steps = torch.zeros(len(formulas), dtype=torch.float64)
        for s in range(0, len(rows), self.max_rows):
            chunk = rows[s: s + self.max_rows]
            pair = torch.tensor([r[0] for r in chunk])
            lp, n = self.log_likelihood([r[1] for r in chunk], [r[2] for r in chunk],
                                        [r[3] for r in chunk])
            logp.index_add_(0, pair, lp)
            steps.index_add_(0, pair, n)
        return (logp / steps.clamp(min=1)).exp().float()

    def log_likelihood(self, formulas: list[Formula], maps: list[Map],
                       actions: list[list[int]]) -> tuple[Tensor, Tensor]:
        """``log p(demo | z)`` ``[n]`` float64 and the demos' lengths ``[n]``."""
        raise NotImplementedError


class RationalScorer(_DemoScorer):
    """``scorer(commands, formulas) -> [N]``: the rational (shortest-path) demonstrator's
    likelihood of each command's demos under the grounded formula (module doc).

    Args:
        demos: per command, its ``(map, actions)`` demonstrations (or ``data.Demo`` objects).
        epsilon: probability of an off-optimal action (``ε``), so one such step costs a factor
            ``≈ ε / 5 · |A*|`` instead of zeroing the reward.
        max_rows: demonstrations per oracle call.
    """

    def __init__(self, demos: Sequence[Sequence], epsilon: float = 0.01, max_rows: int = 512):
        super().__init__(demos, epsilon, max_rows)

    def log_likelihood(self, formulas, maps, actions):
        lengths = torch.tensor([len(a) for a in actions])
        acts = torch.zeros(len(actions), max(int(lengths.max()), 1), dtype=torch.int64)
        for i, a in enumerate(actions):
            acts[i, : len(a)] = torch.tensor(a, dtype=torch.int64)
        optimal, _ = optimal_actions(formulas, maps, acts, lengths, cache=self.cache)
        n = optimal.sum(-1)  # [N, T] shortest first actions
        hit = optimal.gather(-1, acts.unsqueeze(-1)).squeeze(-1)
        eps = self.epsilon
        p = torch.where(hit, (1 - eps) / n.clamp(min=1) + eps / N_ACTIONS,
                        torch.full_like(n, eps / N_ACTIONS, dtype=torch.float64))
        valid = torch.arange(acts.shape[1]) < lengths.unsqueeze(1)
        return (p.log() * valid).sum(1), lengths.double()


class MaxEntScorer(_DemoScorer):
    """``scorer(commands, formulas) -> [N]``: the maximum-entropy demonstrator's likelihood
    of each command's demos (module doc), ``N_z`` counted within the demo's length plus
    ``slack`` steps (capped at the world's horizon).

    Args:
        demos: per command, its ``(map, actions)`` demonstrations (or ``data.Demo`` objects).
        epsilon: weight of the uniform random behaviour in the mixture.
        slack: extra steps beyond each demonstration's length in the count's horizon.
        max_rows: demonstrations per count.
    """

    def __init__(self, demos: Sequence[Sequence], epsilon: float = 0.01, slack: int = 2,
                 max_rows: int = 256):
        super().__init__(demos, epsilon, max_rows)
        if slack < 0:
            raise ValueError(f"slack must be >= 0, got {slack}")
        self.slack = slack

    def log_likelihood(self, formulas, maps, actions):
        lengths = torch.tensor([len(a) for a in actions], dtype=torch.int64)
        horizon = (lengths + self.slack).clamp(max=W.HORIZON)
        counts = count_episodes(formulas, maps, horizon, cache=self.cache)
        first = first_acceptance(formulas, maps, actions, cache=self.cache)
        eps = self.epsilon
        rand = -lengths.double() * math.log(N_ACTIONS) + math.log(eps)
        episode = first == lengths
        ok = torch.log1p(torch.tensor(-eps)).double() - counts.clamp(min=1).log()
        return torch.where(episode, torch.logaddexp(ok, rand), rand), lengths.double()


def first_acceptance(formulas: Sequence[Formula], maps: Sequence[Map],
                     actions: Sequence[Sequence[int]], cache: TransitionCache | None = None
                     ) -> Tensor:
    """The first step at which each replayed demonstration satisfies its (grounded) formula
    ``[n]`` int64 (``-1``: never)."""
    product = TransitionCache() if cache is None else cache
    world, obs = W.start(*maps_to_layout(list(maps)))
    g = product.step(product.initial(list(formulas)), letter_codes(obs.propositions))
    first = torch.where(product.accepting[g], 0, -1)
    for t in range(max((len(a) for a in actions), default=0)):
        a = torch.tensor([seq[t] if t < len(seq) else 0 for seq in actions])
        world, code = step_codes(world, a)
        g = product.step(g, code)
        live = torch.tensor([t < len(seq) for seq in actions])
        first = torch.where((first < 0) & live & product.accepting[g], t + 1, first)
    return first


def count_episodes(formulas: Sequence[Formula], maps: Sequence[Map], horizon: Tensor,
                   cache: TransitionCache | None = None) -> Tensor:
    """``N_z``: per (grounded formula, start map) problem, the number of action sequences of
    at most ``horizon[i]`` steps that end at their first acceptance of the formula ``[n]``
    float64 (episodes of ``docs/spec.md`` "Craft world"; 0 steps if it holds at the start).

    Forward dynamic programming: product states that the oracle's dedup key merges have the
    same future, so their counts add up; accepted rows stop, dead rows are dropped.
    """
    product = TransitionCache() if cache is None else cache
    n = len(formulas)
    world, obs = W.start(*maps_to_layout(list(maps)))
    g = product.step(product.initial(list(formulas)), letter_codes(obs.propositions))
    total = torch.zeros(n, dtype=torch.float64)
    total[product.accepting[g]] = 1.0
    alive = (~product.accepting[g] & ~product.dead[g]).nonzero()[:, 0]
    prob, g, world = alive, g[alive], take_rows(world, alive)
    count = torch.ones(len(prob), dtype=torch.float64)
    for depth in range(1, int(horizon.max()) + 1 if n else 1):
        keep = horizon[prob] >= depth
        prob, g, count = prob[keep], g[keep], count[keep]
        world = take_rows(world, keep.nonzero()[:, 0])
        if len(prob) == 0:
            break
        parent = torch.arange(len(prob)).repeat_interleave(N_ACTIONS)
        world, code = step_codes(take_rows(world, parent), torch.arange(N_ACTIONS).repeat(
            len(prob)))
        prob, g, count = prob[parent], product.step(g[parent], code), count[parent]
        acc = product.accepting[g]
        total.index_add_(0, prob[acc], count[acc])
        live = (~acc & ~product.dead[g]).nonzero()[:, 0]
        prob, g, count, world = prob[live], g[live], count[live], take_rows(world, live)
        key = state_key(prob, world, g, product)
        uniq, inverse = torch.unique(key, return_inverse=True)
        first = torch.full((len(uniq),), len(key), dtype=torch.int64).scatter_reduce_(
            0, inverse, torch.arange(len(key)), "amin")
        count = torch.zeros(len(uniq), dtype=torch.float64).index_add_(0, inverse, count)
        prob, g, world = prob[first], g[first], take_rows(world, first)
    return total


def _pair(demo) -> tuple[Map, list[int]]:
    """``(map, action ids)`` of a ``data.Demo`` or a ``(map, action names)`` pair."""
    m, actions = (demo.map, demo.actions) if hasattr(demo, "map") else demo
    m = m if isinstance(m, Map) else Map.from_json(m)
    return m, [ACTIONS.index(a) for a in actions]
