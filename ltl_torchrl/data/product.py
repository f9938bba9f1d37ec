"""The automaton side of the demonstration oracle (:mod:`.oracle`): letter codes of the
world's propositions, and :class:`TransitionCache`, formulas as products of small component DFAs
with one global state numbering and a lazily filled, tensor-indexed transition table.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor

from ltl_torchrl.envs import world as W
from ltl_torchrl.ltl import PROPOSITIONS, Formula, dfa_for

N_PROPS = len(PROPOSITIONS)
#: Global automaton state ids fit in this many bits (their field in the oracle's dedup key).
STATE_BITS = 23
_PROP_BITS = 1 << torch.arange(N_PROPS)  # [12] bit of each proposition in a letter code
_CLOSER_SHIFT = W.N_OBJECTS  # closer_* are the upper 6 bits of a letter code


def code_to_props(code: int) -> list[str]:
    """The true proposition names (``PROPOSITIONS`` order) of a 12-bit letter code."""
    return [p for j, p in enumerate(PROPOSITIONS) if code >> j & 1]


def letter_codes(propositions: Tensor) -> Tensor:
    """``propositions [n, 12]`` bool to int64 letter codes ``[n]`` (bit j = PROPOSITIONS[j])."""
    return (propositions.long() * _PROP_BITS.to(propositions.device)).sum(1)


def step_codes(world: W.World, action: Tensor) -> tuple[W.World, Tensor]:
    """One world step of every row; the next worlds and their letter codes."""
    world, propositions = W.step_propositions(world, action)
    return world, letter_codes(propositions)


def _split_boolean(f: Formula) -> tuple[list[Formula], tuple]:
    """The top-level ``&``/``|`` structure of ``f``: its components (maximal subformulas of
    another kind, each once) and a tree ``("&" | "|", left, right)`` / ``("c", index)``."""
    components: list[Formula] = []

    def walk(g: Formula):
        if g.op in ("&", "|"):
            return (g.op, walk(g.children[0]), walk(g.children[1]))
        if g not in components:
            components.append(g)
        return ("c", components.index(g))

    return components, walk(f)


def _evaluate(tree: tuple, values: Sequence[bool]) -> bool:
    if tree[0] == "c":
        return values[tree[1]]
    left, right = _evaluate(tree[1], values), _evaluate(tree[2], values)
    return (left and right) if tree[0] == "&" else (left or right)


class _Formula:
    """A formula as a Boolean combination of component DFAs (one component when the formula
    has ``!`` or ``X``, where deadness does not compose)."""

    def __init__(self, f: Formula):
        positive = all(g.op not in ("!", "X") for g in f.subformulas())
        components, self.tree = _split_boolean(f) if positive else ([f], ("c", 0))
        self.dfas = [dfa_for(c) for c in components]
        self.decomposed = positive

    def accepting(self, states: tuple[int, ...]) -> bool:
        return _evaluate(
            self.tree, [d.accepting(s) for d, s in zip(self.dfas, states, strict=True)]
        )

    def dead(self, states: tuple[int, ...]) -> bool:
        # Without ! and X every obligation other than `false` holds on the one-letter all-true
        # trace, so live components can be satisfied together: the combination is live iff
        # its monotone Boolean function holds of the components' liveness.
        live = [not d.dead(s) for d, s in zip(self.dfas, states, strict=True)]
        return not _evaluate(self.tree, live) if self.decomposed else not live[0]

    def mask(self, states: tuple[int, ...]) -> int:
        mask = 0
        for d, s in zip(self.dfas, states, strict=True):
            for p in d.state_atoms(s) if s else d.formula.atoms():
                mask |= 1 << PROPOSITIONS.index(p)
        return mask

    def step(self, states: tuple[int, ...], code: int) -> tuple[int, ...]:
        out = []
        for d, s in zip(self.dfas, states, strict=True):
            letter = 0
            for j, i in enumerate(d.prop_indices):
                letter |= (code >> i & 1) << j
            out.append(d.step(s, letter))
        return tuple(out)


class TransitionCache:
    """Global numbering of the automaton states of many formulas, and their lazy transition
    table.

    A formula's automaton is the product of the DFAs (``ltl.dfa_for``) of its top-level
    ``&``/``|`` components, so the costly progression runs on small automata shared between
    formulas (``G F tree`` occurs in many) and the product only combines their states. Global
    state ``g`` stands for ``(formula, tuple of component states)``; per state we keep tensors
    of acceptance, deadness and the letter mask (the propositions the state's obligations still
    mention, as a 12-bit code mask). The table maps ``g << 12 | (code & mask[g])`` to the
    successor's global id; a miss is computed once in Python. Pass one cache to several
    :func:`~.oracle.solve_batch` calls (as the dataset generator does) to reuse what is learnt.
    """

    def __init__(self):
        self._formulas: list[_Formula] = []
        self._formula_ids: dict[Formula, int] = {}
        self._ids: dict[tuple[int, tuple[int, ...]], int] = {}
        self._of: list[tuple[int, tuple[int, ...]]] = []
        self._new: list[tuple[bool, bool, int]] = []  # registered since the last _refresh
        self.accepting = torch.empty(0, dtype=torch.bool)
        self.dead = torch.empty(0, dtype=torch.bool)
        self.mask = torch.empty(0, dtype=torch.int64)
        self.closer_mask = torch.empty(0, dtype=torch.int64)
        self._keys = torch.empty(0, dtype=torch.int64)  # sorted
        self._next = torch.empty(0, dtype=torch.int64)
        self.misses = 0

    def initial(self, formulas: Sequence[Formula]) -> Tensor:
        """Global ids of the initial states of ``formulas`` (registering new formulas)."""
        out = []
        for f in formulas:
            i = self._formula_ids.get(f)
            if i is None:
                unknown = f.atoms().difference(PROPOSITIONS)
                if unknown:
                    raise ValueError(
                        f"{f}: propositions the world does not observe: {sorted(unknown)}"
                    )
                i = self._formula_ids[f] = len(self._formulas)
                self._formulas.append(_Formula(f))
            out.append(self._id(i, (0,) * len(self._formulas[i].dfas)))
        self._refresh()
        return torch.tensor(out, dtype=torch.int64)

    def _id(self, formula: int, states: tuple[int, ...]) -> int:
        g = self._ids.get((formula, states))
        if g is None:
            g = len(self._of)
            if g >= 1 << STATE_BITS:
                raise RuntimeError("too many automaton states for the dedup key")
            f = self._formulas[formula]
            self._ids[formula, states] = g
            self._of.append((formula, states))
            self._new.append((f.accepting(states), f.dead(states), f.mask(states)))
        return g

    def _refresh(self) -> None:
        if self._new:
            acc, dead, mask = zip(*self._new, strict=True)
            self._new = []
            self.accepting = torch.cat([self.accepting, torch.tensor(acc, dtype=torch.bool)])
            self.dead = torch.cat([self.dead, torch.tensor(dead, dtype=torch.bool)])
            mask = torch.tensor(mask, dtype=torch.int64)
            self.mask = torch.cat([self.mask, mask])
            self.closer_mask = torch.cat([self.closer_mask, mask >> _CLOSER_SHIFT])

    def step(self, g: Tensor, code: Tensor) -> Tensor:
        """Successor global states ``[n]`` of ``g [n]`` on letter codes ``code [n]``."""
        query = (g << N_PROPS) | (code & self.mask[g])
        if len(query) == 0:
            return g.clone()
        pos = torch.searchsorted(self._keys, query).clamp_(max=max(len(self._keys) - 1, 0))
        hit = (
            self._keys[pos] == query
            if len(self._keys)
            else torch.zeros_like(query, dtype=torch.bool)
        )
        if not bool(hit.all()):
            self._learn(torch.unique(query[~hit]))
            pos = torch.searchsorted(self._keys, query)
        return self._next[pos]

    def _learn(self, queries: Tensor) -> None:
        """Compute missing transitions in Python and merge them into the sorted table."""
        successors = []
        low = (1 << N_PROPS) - 1
        for q in queries.tolist():
            formula, states = self._of[q >> N_PROPS]
            successors.append(self._id(formula, self._formulas[formula].step(states, q & low)))
        self.misses += len(successors)
        # merge the sorted new queries into the sorted table (they are disjoint from it)
        at_new = torch.searchsorted(self._keys, queries) + torch.arange(len(queries))
        at_old = torch.searchsorted(queries, self._keys) + torch.arange(len(self._keys))
        keys = torch.empty(len(self._keys) + len(queries), dtype=torch.int64)
        nxt = torch.empty_like(keys)
        keys[at_new], keys[at_old] = queries, self._keys
        nxt[at_new], nxt[at_old] = torch.tensor(successors, dtype=torch.int64), self._next
        self._keys, self._next = keys, nxt
        self._refresh()
