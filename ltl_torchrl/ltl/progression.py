"""Formula progression (rewrite one letter at a time) in a canonical disjunctive normal form.

A progression state is a DNF over *literals*: atoms and temporal subformulas of the original
formula (or their negations), plus ``F true`` ("the suffix is non-empty").  A DNF is a
frozenset of clauses, a clause a frozenset of literals; clauses are kept contradiction-free and
absorbed (no clause contains another).  Literals are drawn from a finite set, so the states
reachable from a formula are finite: this is what makes the DFA and equivalence terminate.

One step is written once (``step``) over an *algebra*: with ``LetterAlgebra`` atoms are the
truth values of a concrete letter and the result is the successor DNF; the DFA plugs in a
decision-diagram algebra to get every successor of a state at once.

Correctness (De Giacomo & Vardi, LTL_f with strong next): for a letter ``σ`` and any suffix
``w`` (possibly empty), ``σ·w ⊨ f`` iff ``w ⊨ progress(f, σ)``, where a formula on the empty
suffix means ``final`` (atoms/X/F/U false, G true).  Hence a trace satisfies ``f`` iff
``final`` holds after progressing through all of its letters.
"""

from __future__ import annotations

from collections.abc import Collection
from functools import lru_cache

from .formula import FALSE, TRUE, Formula, conj, disj
from .semantics import final
from .symbols import FALSE_TOKEN, TRUE_TOKEN

Clause = frozenset  # frozenset[Formula]: conjunction of literals
Dnf = frozenset  # frozenset[Clause]: disjunction of clauses

TRUE_D: Dnf = frozenset({frozenset()})
FALSE_D: Dnf = frozenset()
F_TRUE = Formula("F", (TRUE,))  # true exactly on non-empty suffixes
NOT_F_TRUE = Formula("!", (F_TRUE,))  # true exactly on the empty suffix

def _literal(f: Formula) -> Dnf:
    return frozenset({frozenset({f})})


def _clean(c: Clause) -> Clause | None:
    """Drop contradictory clauses (``None``) and redundant ``F true`` / ``!F true`` parts."""
    negs = [lit.children[0] for lit in c if lit.op == "!"]
    if negs:
        for n in negs:
            if n in c:
                return None
        if NOT_F_TRUE in c:  # the suffix is empty: every obligation is decided by `final`
            return frozenset({NOT_F_TRUE}) if all(final(lit) for lit in c) else None
    if F_TRUE in c and len(c) > 1:
        # an obligation that is false on the empty suffix already forces a non-empty one
        if any(lit is not F_TRUE and not final(lit) for lit in c):
            return c - {F_TRUE}
    return c


def _absorb(clauses) -> Dnf:
    """Keep only the minimal clauses (``a | a & b`` is ``a``)."""
    if len(clauses) <= 1:
        return frozenset(clauses)
    kept: list[Clause] = []
    for c in sorted(clauses, key=len):
        if not any(k <= c for k in kept):
            kept.append(c)
    return frozenset(kept)


def dnf_or(a: Dnf, b: Dnf) -> Dnf:
    if not a or b == TRUE_D:
        return b
    if not b or a == TRUE_D:
        return a
    return _absorb(a | b)


def dnf_and(a: Dnf, b: Dnf) -> Dnf:
    if not a or not b:
        return FALSE_D
    if a == TRUE_D:
        return b
    if b == TRUE_D:
        return a
    out = set()
    for x in a:
        for y in b:
            c = _clean(x | y)
            if c is not None:
                out.add(c)
    return _absorb(out)


def _negate(lit: Formula) -> Formula:
    return lit.children[0] if lit.op == "!" else Formula("!", (lit,))


def dnf_not(a: Dnf) -> Dnf:
    """``!(c1 | c2 ...)`` as ``(!l11 | !l12 ...) & ...``, multiplied out."""
    out = TRUE_D
    for c in a:
        out = dnf_and(out, frozenset(frozenset({_negate(lit)}) for lit in c))
        if not out:
            break
    return out


@lru_cache(maxsize=1 << 16)
def to_dnf(f: Formula) -> Dnf:
    """The DNF of ``f`` over its atoms and temporal subformulas (no progression)."""
    op = f.op
    if op == TRUE_TOKEN:
        return TRUE_D
    if op == FALSE_TOKEN:
        return FALSE_D
    if op == "&":
        return dnf_and(to_dnf(f.children[0]), to_dnf(f.children[1]))
    if op == "|":
        return dnf_or(to_dnf(f.children[0]), to_dnf(f.children[1]))
    if op == "!":
        return dnf_not(to_dnf(f.children[0]))
    return _literal(f)


def dnf_final(d: Dnf) -> bool:
    """``final`` of a DNF: does the empty suffix satisfy it?"""
    return any(all(final(lit) for lit in c) for c in d)


class LetterAlgebra:
    """The algebra of one concrete letter: atoms are its truth values, values are DNFs."""

    __slots__ = ("true",)

    def __init__(self, true: Collection[str]):
        self.true = true

    def atom(self, p: str) -> Dnf:
        return TRUE_D if p in self.true else FALSE_D

    @staticmethod
    def term(d: Dnf) -> Dnf:
        return d

    and_ = staticmethod(dnf_and)
    or_ = staticmethod(dnf_or)
    not_ = staticmethod(dnf_not)


def step(f: Formula, alg, memo: dict):
    """One progression step of ``f`` in algebra ``alg`` (the rules, written once).

    ``alg`` provides ``atom(p)`` (the current letter's ``p``), ``term(dnf)`` (an obligation on
    the rest of the trace) and ``and_``/``or_``/``not_``.  ``memo`` caches shared subformulas.
    """
    r = memo.get(f)
    if r is not None:
        return r
    op, ch = f.op, f.children
    if not ch:
        if op == TRUE_TOKEN:
            r = alg.term(TRUE_D)
        elif op == FALSE_TOKEN:
            r = alg.term(FALSE_D)
        else:
            r = alg.atom(op)
    elif op == "&":
        r = alg.and_(step(ch[0], alg, memo), step(ch[1], alg, memo))
    elif op == "|":
        r = alg.or_(step(ch[0], alg, memo), step(ch[1], alg, memo))
    elif op == "!":
        r = alg.not_(step(ch[0], alg, memo))
    elif op == "F":  # F a  =  a | X F a ; F a is false on the empty suffix
        r = alg.or_(step(ch[0], alg, memo), alg.term(_literal(f)))
    elif op == "G":  # G a  =  a & (end | X G a) ; G a is true on the empty suffix
        r = alg.and_(step(ch[0], alg, memo), alg.term(_literal(f)))
    elif op == "U":  # a U b  =  b | a & X (a U b)
        rest = alg.and_(step(ch[0], alg, memo), alg.term(_literal(f)))
        r = alg.or_(step(ch[1], alg, memo), rest)
    elif op == "X":  # strong next: the rest must be non-empty and satisfy a
        d = to_dnf(ch[0])
        r = alg.term(dnf_and(d, _literal(F_TRUE)) if final(ch[0]) else d)
    else:
        raise ValueError(f"unknown operator {op!r}")
    memo[f] = r
    return r


def step_state(d: Dnf, alg, memo: dict):
    """One step of a DNF state: ``OR_c AND_{l in c} step(l)``."""
    out = alg.term(FALSE_D)
    true = alg.term(TRUE_D)
    for c in d:
        cd = true
        for lit in c:
            cd = alg.and_(cd, step(lit, alg, memo))
            if cd == FALSE_D:
                break
        out = alg.or_(out, cd)
        if out == TRUE_D:
            break
    return out


def progress_dnf(d: Dnf, true: Collection[str]) -> Dnf:
    """Progress a DNF state through one letter (the set of true propositions)."""
    return step_state(d, LetterAlgebra(true), {})


def _key(f: Formula) -> str:
    return str(f)


def dnf_formula(d: Dnf) -> Formula:
    """A DNF as a formula: clauses and literals sorted by their text, left-nested."""
    if not d:
        return FALSE
    clauses = sorted((sorted(c, key=_key) for c in d), key=lambda lits: [_key(x) for x in lits])
    return disj(*(conj(*lits) for lits in clauses))


def normalize(f: Formula) -> Formula:
    """``f`` in the canonical form progression uses (equal obligations become one node)."""
    return dnf_formula(to_dnf(f))


def progress(f: Formula, letter: Collection[str]) -> Formula:
    """``f`` after reading one letter (the set of true propositions), simplified.

    >>> from ltl_torchrl.ltl import parse
    >>> str(progress(parse("F apple & G tree"), {"tree"}))
    'F apple & G tree'
    """
    return _progress(f, frozenset(p for p in f.atoms() if p in letter))


@lru_cache(maxsize=1 << 16)
def _progress(f: Formula, true: frozenset[str]) -> Formula:
    if f.is_constant:
        return f
    return dnf_formula(progress_dnf(to_dnf(f), true))
