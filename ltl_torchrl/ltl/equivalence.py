"""LTL_f equivalence by breadth-first search of the product of two DFAs (the "Exact" metric)."""

from __future__ import annotations

from collections import deque
from functools import lru_cache

from .automaton import DFA, dfa_for
from .formula import Formula


def _joint_moves(a: DFA, s: int, b: DFA, t: int) -> list[tuple[int, int, frozenset[str]]]:
    """``(s', t', letter)`` for every pair of branches of the two decision trees that some
    letter takes together; ``letter`` is one such letter (untested propositions false)."""
    out: list[tuple[int, int, frozenset[str]]] = []
    assign: dict[str, bool] = {}

    def walk(x, y):
        if type(x) is not tuple and type(y) is not tuple:
            out.append((x, y, frozenset(n for n, v in assign.items() if v)))
            return
        first = type(x) is tuple
        name, _, lo, hi = x if first else y
        value = assign.get(name)
        for v, branch in ((False, lo), (True, hi)):
            if value is None or value == v:
                assign[name] = v
                walk(branch, y) if first else walk(x, branch)
        if value is None:
            del assign[name]

    walk(a.tree(s), b.tree(t))
    return out


@lru_cache(maxsize=1 << 14)
def distinguishing_trace(f: Formula, g: Formula) -> tuple[frozenset[str], ...] | None:
    """A shortest non-empty trace accepted by exactly one of ``f``, ``g``; ``None`` if
    they are equivalent.  Each step lists the true propositions (all others false)."""
    if f is g:
        return None
    a, b = dfa_for(f), dfa_for(g)
    start = (0, 0)
    parent: dict[tuple[int, int], tuple | None] = {start: None}
    queue = deque([start])
    while queue:
        pair = queue.popleft()
        for s, t, letter in _joint_moves(a, pair[0], b, pair[1]):
            nxt = (s, t)
            if nxt in parent:
                continue
            parent[nxt] = (pair, letter)
            if a.accepting(s) != b.accepting(t):
                trace, node = [], nxt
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
