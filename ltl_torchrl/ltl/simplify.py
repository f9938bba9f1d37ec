"""Smaller equivalent formulas, for people to read: :func:`simplify`.

A parser's best formula often says one thing twice (``flag | (apple | apple)``); the simplified
form shows what it means. Every rule below is an LTL_f equivalence (each schema is proved with
:func:`~ltl_torchrl.ltl.equivalent` in ``tests/ltl/test_ltl_simplify.py``; an equivalence over
atoms holds for any formulas put in their place) and none makes a formula larger:

- ``&``/``|`` chains are flattened, duplicate operands dropped, and so is every operand that
  another one already implies (absorption: ``a & (a | b)`` -> ``a``, ``a | (a & b)`` -> ``a``),
  then rebuilt left-nested in the order the operands first occur;
- ``! ! a`` -> ``a``;
- runs of ``G``/``F``: ``G G a`` -> ``G a``, ``F F a`` -> ``F a``, and a run holding both
  (``G F G a``, ``F G F a``, ``G G F a``) -> its outer two (``G F a``, ``F G a``): on finite
  traces each of them says "``a`` holds on the last step";
- until: ``a U a`` -> ``a``, ``a U (a U b)`` -> ``a U b``, ``(a U b) U b`` -> ``a U b``, and
  ``F (a U b)`` -> ``F b``.

Evaluation scores what a model decoded, not this form; simplification is for display.

>>> from ltl_torchrl.ltl import parse
>>> str(simplify(parse("flag | (apple | apple)")))
'flag | apple'
>>> str(simplify(parse("G F G (apple & (apple | tree))")))
'G F apple'
"""

from __future__ import annotations

from .formula import Formula, conj, disj

_EVENTUAL = frozenset({"G", "F"})


def simplify(f: Formula) -> Formula:
    """The formula ``f`` rewritten by the module's rules: equivalent, never larger, and a fixed
    point (``simplify(simplify(f)) is simplify(f)``).

    >>> from ltl_torchrl.ltl import parse
    >>> str(simplify(parse("apple & (apple | tree) & F F (pear U flag)")))
    'apple & F flag'
    """
    done: dict[Formula, Formula] = {}
    for node in f.subformulas():  # children before parents
        done[node] = _rewrite(node.op, tuple(done[c] for c in node.children))
    return done[f]


def _operands(f: Formula, op: str) -> list[Formula]:
    """The operands of the ``op`` chain ``f`` (``[f]`` when ``f`` is not an ``op`` node)."""
    if f.op != op:
        return [f]
    return [g for c in f.children for g in _operands(c, op)]


def _chain(op: str, children: tuple[Formula, ...]) -> Formula:
    """The ``&``/``|`` chain of simplified ``children``: flat, deduplicated, absorbed."""
    items = list(dict.fromkeys(g for c in children for g in _operands(c, op)))
    dual = "|" if op == "&" else "&"
    parts = [frozenset(_operands(g, dual)) for g in items]
    # an & operand is implied by any other whose disjuncts it contains (dually for |);
    # of two with the same parts the first one stays
    kept = [g for i, g in enumerate(items)
            if not any(j != i and parts[j] <= parts[i] and (parts[j] != parts[i] or j < i)
                       for j in range(len(items)))]
    return conj(*kept) if op == "&" else disj(*kept)


def _rewrite(op: str, children: tuple[Formula, ...]) -> Formula:
    """The simplified node ``op(children)`` of already simplified ``children``."""
    if op in ("&", "|"):
        return _chain(op, children)
    if op == "!" and children[0].op == "!":
        return children[0].children[0]
    if op in _EVENTUAL:
        (c,) = children
        if c.op == op:  # G G a, F F a
            return c
        if c.op in _EVENTUAL and c.children[0].op in _EVENTUAL:  # G F G a -> G F a
            return _rewrite(op, (_rewrite(c.op, c.children[0].children),))
        if op == "F" and c.op == "U":  # F (a U b) -> F b
            return _rewrite("F", c.children[1:])
    if op == "U":
        a, b = children
        if a is b:
            return a
        if b.op == "U" and b.children[0] is a:  # a U (a U b)
            return b
        if a.op == "U" and a.children[1] is b:  # (a U b) U b
            return a
    return Formula(op, children)
