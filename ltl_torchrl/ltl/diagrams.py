"""Multi-terminal decision diagrams for one progression step: all successors of a state at once.

Running the progression rules (``progression.step``) in this algebra instead of on a concrete
letter gives a diagram that tests the current letter's propositions, in a fixed order, and ends
in the successor obligations (DNFs).  Only propositions that matter are tested.
"""

from __future__ import annotations

from .progression import FALSE_D, TRUE_D, dnf_and, dnf_not, dnf_or


class Node:
    """Decision node: test proposition ``props[var]``; ``lo`` if it is false, ``hi`` if true."""

    __slots__ = ("var", "lo", "hi")

    def __init__(self, var: int, lo, hi):
        self.var, self.lo, self.hi = var, lo, hi


class Diagrams:
    """Hash-consed decision diagrams whose terminals are DNFs (one step's successors).

    Variables are proposition indices (tested in increasing order); every node and terminal is
    canonical, so identity is equality and ``lo is hi`` nodes never exist.
    """

    def __init__(self, bit_of: dict[str, int]):
        self.index = {p: b.bit_length() - 1 for p, b in bit_of.items()}
        self.nodes: dict[tuple, Node] = {}
        self.terms: dict = {TRUE_D: TRUE_D, FALSE_D: FALSE_D}
        self.memo: dict[tuple, object] = {}  # (and?, id(u), id(v)) -> result; operands stay alive
        self.steps: dict = {}  # formula -> diagram of its progression step

    def term(self, d):
        return self.terms.setdefault(d, d)

    def node(self, var: int, lo, hi):
        if lo is hi:
            return lo
        key = (var, id(lo), id(hi))
        n = self.nodes.get(key)
        if n is None:
            n = self.nodes[key] = Node(var, lo, hi)
        return n

    def atom(self, p: str):
        return self.node(self.index[p], FALSE_D, self.term(TRUE_D))

    def and_(self, u, v):
        if u is v or v is TRUE_D:
            return u
        if u is TRUE_D:
            return v
        if u is FALSE_D or v is FALSE_D:
            return FALSE_D
        return self._apply(True, u, v)

    def or_(self, u, v):
        if u is v or v is FALSE_D:
            return u
        if u is FALSE_D:
            return v
        if u is TRUE_D or v is TRUE_D:
            return TRUE_D
        return self._apply(False, u, v)

    def _apply(self, conj: bool, u, v):
        """``u & v`` (``conj``) or ``u | v`` by Shannon expansion on the first tested variable."""
        iu, iv = id(u), id(v)
        key = (conj, iu, iv) if iu < iv else (conj, iv, iu)
        r = self.memo.get(key)
        if r is not None:
            return r
        un, vn = type(u) is Node, type(v) is Node
        if not un and not vn:
            r = self.term(dnf_and(u, v) if conj else dnf_or(u, v))
        else:
            op = self.and_ if conj else self.or_
            if un and (not vn or u.var <= v.var):
                if vn and v.var == u.var:
                    r = self.node(u.var, op(u.lo, v.lo), op(u.hi, v.hi))
                else:
                    r = self.node(u.var, op(u.lo, v), op(u.hi, v))
            else:
                r = self.node(v.var, op(u, v.lo), op(u, v.hi))
        self.memo[key] = r
        return r

    def not_(self, u):
        key = (None, id(u), 0)
        r = self.memo.get(key)
        if r is None:
            if type(u) is Node:
                r = self.node(u.var, self.not_(u.lo), self.not_(u.hi))
            else:
                r = self.term(dnf_not(u))
            self.memo[key] = r
        return r
