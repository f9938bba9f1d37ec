"""Random formulas: the six Manna–Pnueli classes of the paper's grammar, and general formulas.

These are the planner's training distribution.  Class shapes follow Appendix A: a component is
``G P`` (safety), ``F P`` (guarantee), ``G F P`` (recurrence) or ``F G P`` (persistence) with
``P`` a small propositional formula over base atoms; a class formula is a random ``&``/``|``
combination of components (obligation: safety and guarantee, at least one of each;
reactivity: recurrence and persistence, at least one of each).  Sizes count symbols
(``len(f.rpn())``).  Every sampler takes a ``random.Random`` and is deterministic given it.
"""

from __future__ import annotations

import random
from collections.abc import Mapping, Sequence

from .formula import Formula
from .symbols import BASE_ATOMS, PAPER, Formalism

CLASSES = ("safety", "guarantee", "obligation", "recurrence", "persistence", "reactivity")
PREFIXES = {  # component shapes, outermost operator first
    "safety": ("G",), "guarantee": ("F",), "recurrence": ("G", "F"), "persistence": ("F", "G"),
}
CONSTRUCTIONS = ("sequence", "until", "avoid")  # everyday shapes beyond the six classes
COMPOUND = {"obligation": ("safety", "guarantee"), "reactivity": ("recurrence", "persistence")}
PAPER_CLASS_COUNTS = {  # paper Table 1, 1,000 machine-generated commands
    "guarantee": 204, "safety": 264, "recurrence": 243,
    "persistence": 214, "obligation": 52, "reactivity": 23,
}


def sample_prop(
    rng: random.Random,
    max_atoms: int = 2,
    atoms: Sequence[str] = BASE_ATOMS,
    negation: bool = False,
    p_not: float = 0.25,
) -> Formula:
    """``P``: 1..``max_atoms`` atom occurrences joined by random ``&``/``|`` (and ``!``)."""
    return _prop_tree(rng, rng.randint(1, max_atoms), atoms, negation, p_not)


def _prop_tree(rng, m, atoms, negation, p_not) -> Formula:
    if m == 1:
        f = Formula(rng.choice(atoms))
    else:
        k = rng.randint(1, m - 1)
        left = _prop_tree(rng, k, atoms, negation, p_not)
        f = Formula(rng.choice("&|"), (left, _prop_tree(rng, m - k, atoms, negation, p_not)))
    if negation and rng.random() < p_not:
        f = Formula("!", (f,))
    return f


def _prop_within(rng, limit, max_atoms, atoms, negation) -> Formula:
    """A ``P`` of size <= ``limit`` (``limit >= 1``)."""
    m_max = max(1, min(max_atoms, (limit + 1) // 2))
    for _ in range(8):
        f = sample_prop(rng, m_max, atoms, negation)
        if f.size <= limit:
            return f
    return sample_prop(rng, m_max, atoms, False)  # size 2m - 1 <= limit


def _combine(rng: random.Random, parts: list[Formula]) -> Formula:
    """A random binary ``&``/``|`` tree over ``parts`` in their order."""
    if len(parts) == 1:
        return parts[0]
    k = rng.randint(1, len(parts) - 1)
    return Formula(rng.choice("&|"), (_combine(rng, parts[:k]), _combine(rng, parts[k:])))


def sample_formula(
    cls: str,
    rng: random.Random,
    max_size: int | None = None,
    max_atoms: int = 2,
    p_more: float = 0.25,
    atoms: Sequence[str] = BASE_ATOMS,
    formalism: Formalism = PAPER,
) -> Formula:
    """A random formula of Manna–Pnueli class ``cls`` (one of ``CLASSES``).

    ``max_atoms``: atom occurrences per ``P``; ``p_more``: probability of each extra
    component; ``max_size``: bound on the total number of symbols; ``formalism.negation``
    allows ``!`` inside ``P``.
    """
    if cls not in CLASSES:
        raise ValueError(f"unknown class {cls!r}; expected one of {CLASSES}")
    if not 0 <= p_more < 1:
        raise ValueError(f"p_more must be in [0, 1), got {p_more}")
    kinds = list(COMPOUND.get(cls, (cls,)))
    required = len(kinds)
    while rng.random() < p_more:
        kinds.append(rng.choice(COMPOUND.get(cls, (cls,))))
    limit = float("inf") if max_size is None else max_size

    def min_total(ks):
        return sum(len(PREFIXES[k]) + 1 for k in ks) + len(ks) - 1

    if min_total(kinds[:required]) > limit:
        raise ValueError(f"no {cls} formula has at most {max_size} symbols")
    while min_total(kinds) > limit:
        kinds.pop()
    parts: list[Formula] = []
    used = len(kinds) - 1  # the binary operators joining the parts
    for i, kind in enumerate(kinds):
        rest = sum(len(PREFIXES[k]) + 1 for k in kinds[i + 1 :])
        room = limit - used - rest - len(PREFIXES[kind])
        room = 4 * max_atoms if room == float("inf") else room
        p = _prop_within(rng, room, max_atoms, atoms, formalism.negation)
        for op in reversed(PREFIXES[kind]):
            p = Formula(op, (p,))
        parts.append(p)
        used += p.size
    rng.shuffle(parts)
    return _combine(rng, parts)


def safety(rng: random.Random, **bounds) -> Formula:
    return sample_formula("safety", rng, **bounds)


def guarantee(rng: random.Random, **bounds) -> Formula:
    return sample_formula("guarantee", rng, **bounds)


def obligation(rng: random.Random, **bounds) -> Formula:
    return sample_formula("obligation", rng, **bounds)


def recurrence(rng: random.Random, **bounds) -> Formula:
    return sample_formula("recurrence", rng, **bounds)


def persistence(rng: random.Random, **bounds) -> Formula:
    return sample_formula("persistence", rng, **bounds)


def reactivity(rng: random.Random, **bounds) -> Formula:
    return sample_formula("reactivity", rng, **bounds)


def sample_mixed(
    rng: random.Random, weights: Mapping[str, float] | None = None, **bounds
) -> tuple[str, Formula]:
    """``(class, formula)`` with the class drawn by ``weights`` (default: uniform)."""
    weights = weights or {c: 1.0 for c in CLASSES}
    names = [c for c in CLASSES if weights.get(c, 0) > 0]
    cls = rng.choices(names, weights=[weights[c] for c in names])[0]
    return cls, sample_formula(cls, rng, **bounds)


def sample_construction(
    name: str, rng: random.Random, max_atoms: int = 2, p_three: float = 0.25,
    atoms: Sequence[str] = BASE_ATOMS,
) -> Formula:
    """``sequence``: ``F (P1 & F P2)``, three steps ``F (P1 & F (P2 & F P3))`` with probability
    ``p_three``; ``until``: ``P1 U P2``; ``avoid``: ``F P1 & G ! P2``, reach ``P1`` without
    ever meeting ``P2`` (an atom, or with probability ``p_three`` two joined by ``|``, none of
    them in ``P1``); each ``P`` propositional (``sample_prop``)."""
    if name == "until":
        left = sample_prop(rng, max_atoms, atoms)
        return Formula("U", (left, sample_prop(rng, max_atoms, atoms)))
    if name == "avoid":
        goal = sample_prop(rng, max_atoms, atoms)
        rest = [a for a in atoms if a not in goal.atoms()]
        bad = [Formula(a) for a in rng.sample(rest, 2 if rng.random() < p_three else 1)]
        bad = bad[0] if len(bad) == 1 else Formula("|", tuple(bad))
        return Formula("&", (Formula("F", (goal,)), Formula("G", (Formula("!", (bad,)),))))
    if name != "sequence":
        raise ValueError(f"unknown construction {name!r}; expected one of {CONSTRUCTIONS}")
    steps = [sample_prop(rng, max_atoms, atoms) for _ in range(3 if rng.random() < p_three else 2)]
    f = Formula("F", (steps[-1],))
    for p in reversed(steps[:-1]):
        f = Formula("F", (Formula("&", (p, f)),))
    return f


def construction(f: Formula) -> str | None:
    """``sequence``, ``until`` or ``avoid`` for the shapes of :func:`sample_construction`
    (``avoid`` also for ``G ! P`` alone and ``G ! P2 & F P1``), else ``None``."""
    if f.op == "U":
        return "until" if all(c.is_propositional() for c in f.children) else None
    if f.op == "G" and f.children[0].op == "!":
        return "avoid" if f.children[0].is_propositional() else None
    if f.op == "&" and sorted(c.op for c in f.children) == ["F", "G"]:
        goal, never = sorted(f.children, key=lambda c: c.op)
        return ("avoid" if goal.children[0].is_propositional() and construction(never) == "avoid"
                else None)
    depth = 0
    while f.op == "F":
        body = f.children[0]
        if body.is_propositional():
            return "sequence" if depth else None
        if body.op != "&" or not body.children[0].is_propositional():
            return None
        f = body.children[1]
        depth += 1
    return None


def sample_general(
    rng: random.Random,
    max_size: int,
    atoms: Sequence[str] = BASE_ATOMS,
    formalism: Formalism = PAPER,
    min_size: int = 1,
    p_unary: float = 0.35,
) -> Formula:
    """A random formula over every enabled operator (incl. ``U``), size uniform in
    ``[min_size, max_size]``."""
    if not 1 <= min_size <= max_size:
        raise ValueError(f"need 1 <= min_size <= max_size, got {min_size}, {max_size}")
    return _tree(rng, rng.randint(min_size, max_size), atoms, formalism, p_unary)


def _tree(rng, n, atoms, formalism, p_unary) -> Formula:
    if n == 1:
        return Formula(rng.choice(atoms))
    if n == 2 or rng.random() < p_unary:
        return Formula(rng.choice(formalism.unary), (_tree(rng, n - 1, atoms, formalism, p_unary),))
    k = rng.randint(1, n - 2)
    left = _tree(rng, k, atoms, formalism, p_unary)
    right = _tree(rng, n - 1 - k, atoms, formalism, p_unary)
    return Formula(rng.choice(formalism.binary), (left, right))


def _component_kind(f: Formula) -> str | None:
    """``safety``/``guarantee``/``recurrence``/``persistence`` for ``G P``/``F P``/``G F P``/
    ``F G P`` with ``P`` propositional, else ``None``."""
    ops = []
    while f.op in ("G", "F") and len(ops) < 2:
        ops.append(f.op)
        f = f.children[0]
        if f.is_propositional():
            return {("G",): "safety", ("F",): "guarantee", ("G", "F"): "recurrence",
                    ("F", "G"): "persistence"}.get(tuple(ops))
    return None


def syntactic_class(f: Formula) -> str | None:
    """The class whose grammar shape ``f`` has (see module docstring), or ``None``."""
    kinds = set()
    stack = [f]
    while stack:
        g = stack.pop()
        if g.op in ("&", "|"):
            stack.extend(g.children)
            continue
        kind = _component_kind(g)
        if kind is None:
            return None
        kinds.add(kind)
    if len(kinds) == 1:
        return kinds.pop()
    for cls, pair in COMPOUND.items():
        if kinds == set(pair):
            return cls
    return None
