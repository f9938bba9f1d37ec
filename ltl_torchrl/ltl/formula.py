"""Immutable, interned LTL_f formula nodes: one object per distinct tree, so ``==`` is ``is``.

Interning makes equality and hashing O(1) (identity) and lets progression build many nodes
cheaply; the table holds nodes weakly, so formulas nobody references are freed.
"""

from __future__ import annotations

import weakref
from collections.abc import Iterator

from .symbols import (
    ARITY,
    CONSTANTS,
    FALSE_TOKEN,
    PRECEDENCE,
    PRETTY,
    RIGHT_ASSOC,
    TEMPORAL,
    TRUE_TOKEN,
)

_TABLE: dict[tuple, weakref.KeyedRef] = {}


def _forget(ref: weakref.KeyedRef) -> None:
    """Weakref callback: drop a dead node's interning entry (unless already replaced)."""
    table = _TABLE
    if table is not None and table.get(ref.key) is ref:
        del table[ref.key]


class Formula:
    """An LTL_f formula node: ``op`` (atom name, constant or operator token) and ``children``.

    ``Formula(op, children)`` returns the unique node for that tree.  Use the helpers
    (``Atom``, ``G``, ``F``, ``X``, ``Not``, ``U``, ``And``, ``Or``, ``TRUE``, ``FALSE``) or
    ``parse``.  ``size`` is the number of symbols (``len(f.rpn())``).

    >>> f = And(G(Or(Atom("apple"), Atom("tree"))), F(Atom("flag")))
    >>> str(f), f.rpn()
    ('G (apple | tree) & F flag', ['apple', 'tree', '|', 'G', 'flag', 'F', '&'])
    """

    __slots__ = ("op", "children", "size", "_str", "_rpn", "_atoms", "__weakref__")

    op: str
    children: tuple[Formula, ...]
    size: int

    def __new__(cls, op: str, children: tuple[Formula, ...] = ()) -> Formula:
        if type(children) is not tuple:
            children = tuple(children)
        key = (op, children)
        ref = _TABLE.get(key)
        if ref is not None:
            node = ref()
            if node is not None:
                return node
        return cls._create(op, children, key)

    @classmethod
    def _create(cls, op: str, children: tuple[Formula, ...], key: tuple) -> Formula:
        if not isinstance(op, str) or not op:
            raise TypeError(f"formula op must be a non-empty str, got {op!r}")
        if len(children) != ARITY.get(op, 0):
            raise ValueError(f"{op!r} takes {ARITY.get(op, 0)} operands, got {len(children)}")
        size = 1
        for c in children:
            if not isinstance(c, Formula):
                raise TypeError(f"formula children must be Formula, got {type(c).__name__}")
            size += c.size
        node = object.__new__(cls)
        setattr_ = object.__setattr__
        setattr_(node, "op", op)
        setattr_(node, "children", children)
        setattr_(node, "size", size)
        setattr_(node, "_str", None)
        setattr_(node, "_rpn", None)
        setattr_(node, "_atoms", None)
        _TABLE[key] = weakref.KeyedRef(node, _forget, key)
        return node

    def __setattr__(self, name, value):
        raise AttributeError("Formula is immutable")

    def __reduce__(self):
        return (Formula, (self.op, self.children))

    def __copy__(self):
        return self

    def __deepcopy__(self, memo):
        return self

    # ---- structure -------------------------------------------------------------------
    @property
    def is_atom(self) -> bool:
        """A proposition name (a leaf that is not ``true``/``false``)."""
        return not self.children and self.op not in CONSTANTS

    @property
    def is_constant(self) -> bool:
        return self.op in CONSTANTS

    @property
    def is_temporal(self) -> bool:
        """Whether the top operator is temporal (``G F X U``)."""
        return self.op in TEMPORAL

    def is_propositional(self) -> bool:
        """No temporal operator anywhere in the tree."""
        return self.op not in TEMPORAL and all(c.is_propositional() for c in self.children)

    def atoms(self) -> frozenset[str]:
        """The proposition names occurring in the formula."""
        a = self._atoms
        if a is None:
            if not self.children:
                a = frozenset() if self.op in CONSTANTS else frozenset((self.op,))
            else:
                a = frozenset().union(*(c.atoms() for c in self.children))
            object.__setattr__(self, "_atoms", a)
        return a

    def depth(self) -> int:
        """Height of the tree: 1 for a leaf."""
        return 1 + max((c.depth() for c in self.children), default=0)

    def subformulas(self) -> Iterator[Formula]:
        """Each distinct subformula once, children before parents (post-order)."""
        seen: set[Formula] = set()
        stack: list[tuple[Formula, bool]] = [(self, False)]
        while stack:
            node, expanded = stack.pop()
            if node in seen:
                continue
            if expanded or not node.children:
                seen.add(node)
                yield node
            else:
                stack.append((node, True))
                stack.extend((c, False) for c in reversed(node.children))

    # ---- printing --------------------------------------------------------------------
    def rpn(self) -> list[str]:
        """Post-order (reverse Polish) tokens: the model-facing form."""
        r = self._rpn
        if r is None:
            r = sum((c._rpn_tuple() for c in self.children), ()) + (self.op,)
            object.__setattr__(self, "_rpn", r)
        return list(r)

    def _rpn_tuple(self) -> tuple[str, ...]:
        if self._rpn is None:
            self.rpn()
        return self._rpn

    def __str__(self) -> str:
        s = self._str
        if s is None:
            s = _infix(self, None)
            object.__setattr__(self, "_str", s)
        return s

    def pretty(self) -> str:
        """Human form with ``□ ◇ ○ ¬ ∧ ∨ U`` (parses back too)."""
        return _infix(self, PRETTY)

    def __repr__(self) -> str:
        return f"<Formula {str(self)!r}>"

    # ---- sugar: f & g, f | g, ~f -----------------------------------------------------
    def __and__(self, other: Formula) -> Formula:
        return Formula("&", (self, other))

    def __or__(self, other: Formula) -> Formula:
        return Formula("|", (self, other))

    def __invert__(self) -> Formula:
        return Formula("!", (self,))


def _infix(f: Formula, sym: dict[str, str] | None) -> str:
    """Canonical infix with the fewest parentheses the precedence table allows."""
    ch = f.children
    if not ch:
        return f.op
    text = str if sym is None else (lambda g: _infix(g, sym))
    if len(ch) == 1:
        c = ch[0]
        s = text(c)
        if len(c.children) == 2:
            s = f"({s})"
        if sym is None:
            return f"!{s}" if f.op == "!" else f"{f.op} {s}"
        return f"{sym[f.op]}{s}"
    p = PRECEDENCE[f.op]
    right_assoc = f.op in RIGHT_ASSOC
    left, right = ch
    ls, rs = text(left), text(right)
    if len(left.children) == 2:
        lp = PRECEDENCE[left.op]
        if lp < p or (lp == p and right_assoc):
            ls = f"({ls})"
    if len(right.children) == 2:
        rp = PRECEDENCE[right.op]
        if rp < p or (rp == p and not right_assoc):
            rs = f"({rs})"
    op = f.op if sym is None else sym[f.op]
    return f"{ls} {op} {rs}"


# ---- helper constructors -------------------------------------------------------------
def Atom(name: str) -> Formula:
    return Formula(name)


def Not(f: Formula) -> Formula:
    return Formula("!", (f,))


def G(f: Formula) -> Formula:
    return Formula("G", (f,))


def F(f: Formula) -> Formula:
    return Formula("F", (f,))


def X(f: Formula) -> Formula:
    return Formula("X", (f,))


def U(a: Formula, b: Formula) -> Formula:
    return Formula("U", (a, b))


def And(a: Formula, b: Formula) -> Formula:
    return Formula("&", (a, b))


def Or(a: Formula, b: Formula) -> Formula:
    return Formula("|", (a, b))


TRUE = Formula(TRUE_TOKEN)
FALSE = Formula(FALSE_TOKEN)


def _fold(op: str, unit: Formula, fs: tuple[Formula, ...]) -> Formula:
    """Left-nested ``f0 op f1 op ...``; ``unit`` when empty."""
    if not fs:
        return unit
    out = fs[0]
    for f in fs[1:]:
        out = Formula(op, (out, f))
    return out


def conj(*fs: Formula) -> Formula:
    """Left-nested ``f0 & f1 & ...``; ``TRUE`` when empty."""
    return _fold("&", TRUE, fs)


def disj(*fs: Formula) -> Formula:
    """Left-nested ``f0 | f1 | ...``; ``FALSE`` when empty."""
    return _fold("|", FALSE, fs)
