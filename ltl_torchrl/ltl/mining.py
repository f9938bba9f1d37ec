"""Specification mining: the smallest formulas that explain where each demonstration ends.

An episode ends at the first acceptance of its formula (``docs/spec.md`` §2), so a formula
``z`` can only explain a demonstration whose trace it first satisfies at the last step. This
module enumerates a hypothesis space — Boolean combinations (``&``, ``|``) of up to
``max_terms`` *terms*, a term being a temporal chain (``F``, ``G``, ``G F``, ``F G`` by
default) over an atom or a conjunction / disjunction of two atoms, the normal forms of the
Manna–Pnueli classes — over the atoms the demonstrations make true, and keeps the formulas
first satisfied exactly at the end of every trace, smallest first. Formulas are grounded
(``ltl.ground``) for the check, as everywhere else.

Terms are checked once on every prefix of every trace (their DFAs); a combination's
acceptance on the prefixes is the same Boolean combination of its terms', so all
combinations are checked at once as bit vectors.

>>> from ltl_torchrl.ltl import parse
>>> trace = [set(), {"closer_flag"}, {"flag", "closer_flag"}, {"closer_tree"},
...          {"tree", "closer_tree"}]
>>> found = mine([trace], limit=40)
>>> [str(f) for f in found[:3]], parse("F flag & F tree") in found, parse("F flag") in found
(['F tree', 'G F tree', 'F G tree'], True, False)

The trace alone does not say that the flag mattered: a reward that models the demonstrator
(``data.demonstrators``) ranks these.
"""

from __future__ import annotations

import functools
import heapq
import itertools
from collections.abc import Collection, Sequence

from .automaton import dfa_for
from .formula import Formula
from .semantics import ground
from .symbols import BASE_ATOMS

Trace = Sequence[Collection[str]]
CHAINS = (("F",), ("G",), ("G", "F"), ("F", "G"))  # outermost operator first
JOINS = ("&", "|")


def terms(atoms: Sequence[str], chains: Sequence[Sequence[str]] = CHAINS,
          constructions: bool = False) -> list[Formula]:
    """Every chain over every atom and every ``a & b`` / ``a | b`` of two atoms; with
    ``constructions`` also ``F (a & F b)`` and ``a U b`` for every ordered pair of atoms (the
    everyday grammar's sequencing and until)."""
    bases = [Formula(a) for a in atoms] + [
        Formula(op, (Formula(a), Formula(b)))
        for a, b in itertools.combinations(atoms, 2) for op in JOINS]
    out = []
    for chain in chains:
        for b in bases:
            f = b
            for op in reversed(chain):
                f = Formula(op, (f,))
            out.append(f)
    if constructions:
        for a, b in itertools.permutations(map(Formula, atoms), 2):
            out += [Formula("F", (Formula("&", (a, Formula("F", (b,)))),)), Formula("U", (a, b))]
    return out


def touched_atoms(traces: Sequence[Trace]) -> list[str]:
    """The base atoms true at some step of some trace, in ``BASE_ATOMS`` order."""
    seen = set().union(*(set(step) for trace in traces for step in trace))
    return [a for a in BASE_ATOMS if a in seen]


def mine(traces: Sequence[Trace], atoms: Sequence[str] | None = None, max_terms: int = 3,
         limit: int = 16, max_size: int = 20, chains: Sequence[Sequence[str]] = CHAINS,
         cover: bool = False, constructions: bool = False) -> list[Formula]:
    """The ``limit`` smallest formulas of the hypothesis space (module doc) over ``atoms``
    (default: :func:`touched_atoms`) first satisfied at the last step of every trace, at most
    ``max_size`` symbols; ties in size keep the enumeration order (fewer terms first, then
    terms in :func:`terms` order). ``cover``: only formulas that use every one of ``atoms``
    (the atoms a command names, which its meaning mentions whether or not a trace visits
    them). ``constructions`` adds sequencing and until terms (:func:`terms`)."""
    if not 1 <= max_terms <= 3:
        raise ValueError(f"max_terms must be 1, 2 or 3, got {max_terms}")
    atoms = touched_atoms(traces) if atoms is None else list(atoms)
    pool = terms(atoms, chains, constructions)
    if not pool or not traces:
        return []
    # one bit per (trace, prefix): bit set when the formula accepts that prefix
    offsets = list(itertools.accumulate((len(t) for t in traces), initial=0))
    target = sum(1 << (offsets[d + 1] - 1) for d in range(len(traces)))  # the last steps
    bits = []
    for f in pool:
        dfa = dfa_for(ground(f))
        bits.append(sum(1 << (offsets[d] + k) for d, trace in enumerate(traces)
                        for k, ok in enumerate(dfa.run(trace)) if ok))
    sizes = [f.size for f in pool]
    bit = {a: 1 << i for i, a in enumerate(atoms)}
    uses = [sum(bit[a] for a in f.atoms()) for f in pool]  # each term's atoms, one bit each
    every = (1 << len(atoms)) - 1
    covering = [i for i, b in enumerate(bits) if b & target == target]  # may sit under an `&`
    clean = [i for i, b in enumerate(bits) if b & ~target == 0]  # may sit under an `|`
    found: list[tuple[int, int, tuple]] = []  # (size, order, parts)

    def keep(size: int, *parts) -> None:
        """Record a solution: term indices and operators, left-nested, if small enough (and,
        with ``cover``, over every atom)."""
        if size <= max_size and (not cover or functools.reduce(
                int.__or__, (uses[i] for i in parts[::2])) == every):
            found.append((size, len(found), parts))

    def build(parts: tuple) -> Formula:
        f = pool[parts[0]]
        for op, j in zip(parts[1::2], parts[2::2], strict=True):
            f = Formula(op, (f, pool[j]))
        return f

    for i in range(len(pool)):
        if bits[i] == target:
            keep(sizes[i], i)
    if max_terms >= 2:
        for op, group, fold in (("&", covering, int.__and__), ("|", clean, int.__or__)):
            for i, j in itertools.combinations(group, 2):
                if fold(bits[i], bits[j]) == target:
                    keep(sizes[i] + sizes[j] + 1, i, op, j)
            if max_terms >= 3:
                for i, j, k in itertools.combinations(group, 3):
                    if fold(fold(bits[i], bits[j]), bits[k]) == target:
                        keep(sizes[i] + sizes[j] + sizes[k] + 2, i, op, j, op, k)
    if max_terms >= 3:  # (a & b) | s and (a | b) & s
        for inner, outer, group in (("&", "|", clean), ("|", "&", covering)):
            for a, b in itertools.combinations(range(len(pool)), 2):
                pair = bits[a] & bits[b] if inner == "&" else bits[a] | bits[b]
                if (pair & ~target if outer == "|" else target & ~pair):
                    continue  # the pair alone already breaks the outer operator's condition
                for c in group:
                    value = pair | bits[c] if outer == "|" else pair & bits[c]
                    if c not in (a, b) and value == target:
                        keep(sizes[a] + sizes[b] + sizes[c] + 2, a, inner, b, outer, c)
    return [build(parts) for _, _, parts in heapq.nsmallest(limit, found)]
