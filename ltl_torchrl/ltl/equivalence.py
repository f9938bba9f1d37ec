"""LTL_f equivalence by breadth-first search of the product of two DFAs (the "Exact" metric).

Both formulas are first put in a canonical form (``&``/``|`` chains flattened, duplicate
operands dropped, the rest sorted), so formulas that differ only by reordering compare in
microseconds; the product search is bounded by :data:`MAX_PRODUCT_TRANSITIONS` and raises
:class:`EquivalenceLimitError` past it rather than run for minutes (a conjunction of a dozen
``G F p`` terms has thousands of DFA states, each with thousands of transitions).
"""

from __future__ import annotations

from collections import deque
from functools import lru_cache

from .automaton import DFA, dfa_for
from .formula import Formula

#: The most joint transitions (pairs of DFA branches) one comparison explores: twice what the
#: costliest pairs of the datasets' formulas need (equivalent grounded class formulas of 20
#: symbols, about 100,000); a pathological pair stops within about half a minute.
MAX_PRODUCT_TRANSITIONS = 200_000


class EquivalenceLimitError(ValueError):
    """Two formulas too large to compare within :data:`MAX_PRODUCT_TRANSITIONS`."""


def canonical(f: Formula) -> Formula:
    """``f`` with every ``&``/``|`` chain flattened, deduplicated and sorted (by text), rebuilt
    left-nested: equal for formulas that differ by associativity, commutativity or
    idempotence of ``&``/``|`` only."""
    done: dict[Formula, Formula] = {}
    for node in f.subformulas():  # children first
        children = tuple(done[c] for c in node.children)
        if node.op in ("&", "|"):
            operands: set[Formula] = set()
            for c in children:
                stack = [c]
                while stack:
                    g = stack.pop()
                    if g.op == node.op:
                        stack += g.children
                    else:
                        operands.add(g)
            first, *rest = sorted(operands, key=str)
            for g in rest:
                first = Formula(node.op, (first, g))
            done[node] = first
        else:
            done[node] = Formula(node.op, children)
    return done[f]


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
    they are equivalent.  Each step lists the true propositions (all others false).

    Raises:
        EquivalenceLimitError: the search would explore more than
            :data:`MAX_PRODUCT_TRANSITIONS` joint transitions.
    """
    f, g = canonical(f), canonical(g)
    if f is g:
        return None
    a, b = dfa_for(f), dfa_for(g)
    start = (0, 0)
    parent: dict[tuple[int, int], tuple | None] = {start: None}
    queue = deque([start])
    explored = 0
    while queue:
        pair = queue.popleft()
        moves = _joint_moves(a, pair[0], b, pair[1])
        explored += len(moves)
        if explored > MAX_PRODUCT_TRANSITIONS:
            raise EquivalenceLimitError(
                f"cannot compare {str(f)[:80]!r} and {str(g)[:80]!r} within "
                f"{MAX_PRODUCT_TRANSITIONS} product transitions ({len(parent)} state pairs "
                f"so far; {a.num_states} and {b.num_states} DFA states)"
            )
        for s, t, letter in moves:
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

    Reorderings of ``&``/``|`` operands are recognised without a product; otherwise
    :class:`EquivalenceLimitError` bounds the search (:func:`distinguishing_trace`).

    >>> from ltl_torchrl.ltl import parse
    >>> equivalent(parse("G F apple"), parse("F G apple"))
    True
    """
    return distinguishing_trace(f, g) is None


@lru_cache(maxsize=1 << 14)
def first_acceptance_equivalent(f: Formula, g: Formula) -> bool:
    """Whether ``f`` and ``g`` are first satisfied at the same step of every finite trace.

    Episodes end at the first acceptance (``docs/spec.md`` "Craft world"), so no
    demonstration tells such formulas apart: ``F a`` and ``G F a`` are not equivalent, but
    both first hold where ``a`` first does. The product search stops where both accept.

    >>> from ltl_torchrl.ltl import parse
    >>> first_acceptance_equivalent(parse("F apple"), parse("G F apple"))
    True
    >>> first_acceptance_equivalent(parse("F apple"), parse("F (apple & F tree)"))
    False
    """
    if f is g:
        return True
    a, b = dfa_for(f), dfa_for(g)
    seen, queue = {(0, 0)}, deque([(0, 0)])
    while queue:
        s0, t0 = queue.popleft()
        for s, t, _ in _joint_moves(a, s0, b, t0):
            if a.accepting(s) != b.accepting(t):
                return False
            if not a.accepting(s) and (s, t) not in seen:
                seen.add((s, t))
                queue.append((s, t))
    return True
