"""Hypothesis strategies and brute-force helpers shared by the tests/ltl modules."""

from __future__ import annotations

import itertools

from hypothesis import strategies as st

from ltl_torchrl.ltl import FALSE, FULL, TRUE, Atom, Formula, accepts

ABC = ("a", "b", "c")


def formulas(atoms=ABC, formalism=FULL, max_leaves=6, constants=False):
    """Random formulas over ``atoms`` using the operators ``formalism`` enables."""
    leaves = [Atom(a) for a in atoms] + ([TRUE, FALSE] if constants else [])
    leaf = st.sampled_from(leaves)

    def extend(children):
        unary = st.builds(lambda op, c: Formula(op, (c,)), st.sampled_from(formalism.unary),
                          children)
        binary = st.builds(lambda op, a, b: Formula(op, (a, b)),
                           st.sampled_from(formalism.binary), children, children)
        return unary | binary

    return st.recursive(leaf, extend, max_leaves=max_leaves)


def traces(atoms=ABC, max_len=6):
    """Non-empty traces: lists of sets of true propositions."""
    return st.lists(st.frozensets(st.sampled_from(atoms)), min_size=1, max_size=max_len)


def all_letters(props):
    props = sorted(props)
    return [frozenset(c) for r in range(len(props) + 1) for c in itertools.combinations(props, r)]


def all_traces(props, max_len):
    """Every non-empty trace over ``props`` up to ``max_len`` steps."""
    letters = all_letters(props)
    for n in range(1, max_len + 1):
        yield from (list(t) for t in itertools.product(letters, repeat=n))


def brute_force_difference(f, g, props, max_len):
    """A short trace on which direct evaluation of ``f`` and ``g`` differs, or ``None``."""
    for t in all_traces(props, max_len):
        if accepts(f, t) != accepts(g, t):
            return t
    return None
