"""One-edit neighbours of a formula: the moves of the IML memory's local search
(``losses.iml.edit_round``), which looks next to a remembered formula for accepted ones that
name one more object, another object, or one fewer — and, with ``wraps``, put one more
temporal operator around a subformula (``a & b`` to ``F a & b``), so that a search can climb
from the objects to the operators.

>>> from ltl_torchrl.ltl import parse
>>> [str(g) for g in neighbours(parse("F (apple | pear)"), ["apple", "pear", "tree"])]
['F (apple | pear) | tree', 'F (apple | pear) & tree', 'apple | pear', 'F apple', 'F pear', \
'F (tree | pear)', 'F (apple | tree)']
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

from .formula import Formula


def _inner(f: Formula, new: Sequence[str], wraps: Sequence[str]) -> Iterator[Formula]:
    """``f`` with one node replaced by one of its children, wrapped in an operator of
    ``wraps``, or (an atom) renamed to a ``new`` one, nodes in pre-order."""
    yield from f.children
    yield from (Formula(op, (f,)) for op in wraps)
    if f.is_atom:
        yield from (Formula(a) for a in new)
    for i, child in enumerate(f.children):
        for g in _inner(child, new, wraps):
            yield Formula(f.op, f.children[:i] + (g,) + f.children[i + 1:])


def neighbours(f: Formula, atoms: Sequence[str], joins: Sequence[str] = ("|", "&"),
               max_size: int | None = None, wraps: Sequence[str] = ()) -> list[Formula]:
    """The distinct formulas one edit away from ``f``, in a fixed order: ``f`` joined with an
    atom of ``atoms`` it does not name by an operator of ``joins`` (``f | a``; at the root
    only, so that a growing disjunction keeps one shape), a node replaced by one of its
    children (drop an operator or an operand), a node wrapped in a unary operator of
    ``wraps`` (``G a`` to ``F G a`` or ``G F a``), or an atom renamed to one ``f`` does not
    name. At most ``max_size`` symbols when given.

    >>> from ltl_torchrl.ltl import parse
    >>> [str(g) for g in neighbours(parse("apple & tree"), [], wraps=["F"])]
    ['apple', 'tree', 'F (apple & tree)', 'F apple & tree', 'apple & F tree']
    """
    new = [a for a in atoms if a not in f.atoms()]
    joined = [Formula(op, (f, Formula(a))) for op in joins for a in new]
    out = dict.fromkeys(g for g in (*joined, *_inner(f, new, wraps))
                        if g is not f and (max_size is None or g.size <= max_size))
    return list(out)
