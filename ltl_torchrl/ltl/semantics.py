"""LTL_f meaning of a formula: grounding, direct trace evaluation, and empty-suffix acceptance.

Semantics follow De Giacomo & Vardi (2013) on non-empty finite traces, with strong next:
``X f`` is false at the last step, ``G f`` only constrains the steps that exist.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence
from functools import lru_cache

from .formula import Formula
from .symbols import BASE_ATOMS, FALSE_TOKEN, TRUE_TOKEN

_BASE = frozenset(BASE_ATOMS)


@lru_cache(maxsize=1 << 16)
def ground(f: Formula) -> Formula:
    """Replace every base atom ``p`` by ``(closer_p U p)`` (paper §4); other atoms stay."""
    if not f.children:
        if f.op in _BASE:
            return Formula("U", (Formula(f"closer_{f.op}"), f))
        return f
    return Formula(f.op, tuple(ground(c) for c in f.children))


def check_step(step, t: int | None = None) -> None:
    """Raise ``TypeError`` unless ``step`` (step ``t`` of a trace) is a collection of proposition
    names: a ``str`` step would be read per character, or tested as a substring."""
    if (isinstance(step, str | bytes) or not isinstance(step, Collection)
            or not all(isinstance(p, str) for p in step)):
        where = "a trace step" if t is None else f"trace step {t}"
        raise TypeError(f"{where} is {step!r}: a step is a set of proposition names (not a str)")


def accepts(f: Formula, trace: Sequence[Collection[str]]) -> bool:
    """Whether the non-empty finite ``trace`` (sets of true propositions, step 0 first)
    satisfies ``f``, by direct evaluation of the LTL_f definition at every position.

    Raises ``ValueError`` for an empty trace and ``TypeError`` for a ``str`` trace or a step
    that is not a collection of names (:func:`check_step`).

    >>> from ltl_torchrl.ltl import parse
    >>> accepts(parse("F apple & G !pear"), [set(), {"apple"}])
    True
    """
    if isinstance(trace, str | bytes):
        raise TypeError(f"a trace is a sequence of steps (sets of names), not the str {trace!r}")
    n = len(trace)
    if n == 0:
        raise ValueError("LTL_f traces are non-empty")
    for t, step in enumerate(trace):
        check_step(step, t)
    return _values(f, trace, n, {})[0]


def _values(f: Formula, trace: Sequence[Collection[str]], n: int, memo: dict) -> list[bool]:
    """Truth of ``f`` at each position 0..n-1 (memoised per shared subformula)."""
    v = memo.get(f)
    if v is not None:
        return v
    op, ch = f.op, f.children
    if not ch:
        if op == TRUE_TOKEN:
            v = [True] * n
        elif op == FALSE_TOKEN:
            v = [False] * n
        else:
            v = [op in s for s in trace]
    elif op == "&":
        left, right = _values(ch[0], trace, n, memo), _values(ch[1], trace, n, memo)
        v = [x and y for x, y in zip(left, right, strict=True)]
    elif op == "|":
        left, right = _values(ch[0], trace, n, memo), _values(ch[1], trace, n, memo)
        v = [x or y for x, y in zip(left, right, strict=True)]
    elif op == "!":
        v = [not x for x in _values(ch[0], trace, n, memo)]
    elif op == "X":
        v = _values(ch[0], trace, n, memo)[1:] + [False]
    elif op in ("F", "G"):
        c = _values(ch[0], trace, n, memo)
        v = [False] * n
        acc = op == "G"
        for i in range(n - 1, -1, -1):
            acc = (c[i] or acc) if op == "F" else (c[i] and acc)
            v[i] = acc
    elif op == "U":
        a, b = _values(ch[0], trace, n, memo), _values(ch[1], trace, n, memo)
        v = [False] * n
        acc = False
        for i in range(n - 1, -1, -1):
            acc = b[i] or (a[i] and acc)
            v[i] = acc
    else:
        raise ValueError(f"unknown operator {op!r}")
    memo[f] = v
    return v


@lru_cache(maxsize=1 << 16)
def final(f: Formula) -> bool:
    """Truth of ``f`` on the empty suffix: atoms, ``X``, ``F``, ``U`` false; ``G`` true.

    After progressing ``f`` through the letters of a trace, the trace satisfies ``f`` iff
    ``final`` holds for the result (the "trace ends here" test).
    """
    op = f.op
    if op == "G" or op == TRUE_TOKEN:
        return True
    if op == "!":
        return not final(f.children[0])
    if op == "&":
        return final(f.children[0]) and final(f.children[1])
    if op == "|":
        return final(f.children[0]) or final(f.children[1])
    return False
