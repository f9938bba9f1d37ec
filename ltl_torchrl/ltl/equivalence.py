"""LTL_f equivalence by breadth-first search of the product of two DFAs (the "Exact" metric)."""

from __future__ import annotations

from collections import deque
from functools import lru_cache

from .automaton import dfa_for
from .formula import Formula


@lru_cache(maxsize=1 << 14)
def distinguishing_trace(f: Formula, g: Formula) -> tuple[frozenset[str], ...] | None:
    """A shortest non-empty trace accepted by exactly one of ``f``, ``g``; ``None`` if
    they are equivalent.  Each step lists the true propositions (all others false)."""
    if f is g:
        return None
    a, b = dfa_for(f), dfa_for(g)
    bit_a, bit_b = a._bit, b._bit
    start = (0, 0)
    parent: dict[tuple[int, int], tuple | None] = {start: None}
    queue = deque([start])
    while queue:
        pair = queue.popleft()
        s, t = pair
        names = sorted(a.state_atoms(s) | b.state_atoms(t))
        letters_a, letters_b = [0], [0]  # index i: names[j] true iff bit j of i
        for p in names:
            pa, pb = bit_a.get(p, 0), bit_b.get(p, 0)
            letters_a += [x | pa for x in letters_a]
            letters_b += [x | pb for x in letters_b]
        for i, (la, lb) in enumerate(zip(letters_a, letters_b)):
            nxt = (a.step(s, la), b.step(t, lb))
            if nxt in parent:
                continue
            letter = frozenset(p for j, p in enumerate(names) if i >> j & 1)
            parent[nxt] = (pair, letter)
            if a.accepting(nxt[0]) != b.accepting(nxt[1]):
                trace = []
                node = nxt
                while parent[node] is not None:
                    node, step = parent[node]
                    trace.append(step)
                return tuple(reversed(trace))
            queue.append(nxt)
    return None


def equivalent(f: Formula, g: Formula) -> bool:
    """Whether ``f`` and ``g`` agree on every non-empty finite trace (LTL_f equivalence).

    >>> from ltl_torchrl.ltl import parse
    >>> equivalent(parse("G F apple"), parse("F G apple"))
    True
    """
    return distinguishing_trace(f, g) is None
