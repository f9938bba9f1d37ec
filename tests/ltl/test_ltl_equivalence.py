"""LTL_f equivalence by DFA product: known identities, rewrites, and brute-force agreement."""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from ltl_strategies import brute_force_difference, formulas

from ltl_torchrl.ltl import (
    FULL,
    TRUE,
    Atom,
    EquivalenceLimitError,
    F,
    Formula,
    G,
    Not,
    Or,
    U,
    X,
    accepts,
    distinguishing_trace,
    equivalence,
    equivalent,
    ground,
    normalize,
    parse,
)


def P(text):
    return parse(text, atoms=None)


@pytest.mark.parametrize(
    "f, g",
    [
        ("G F p", "F G p"),
        ("F (closer_p U p)", "F p"),
        ("F a | F b", "F (a | b)"),
        ("G a & G b", "G (a & b)"),
        ("G F p", "F (p & !X true)"),  # "p at the last step"
        ("F F a", "F a"),
        ("G G a", "G a"),
        ("true U a", "F a"),
        ("!F !a", "G a"),
        ("a U b", "b | a & X (a U b)"),
        ("!X a", "!X true | X !a"),
        ("G (!a | b)", "!F (a & !b)"),
        ("false", "G X a"),
    ],
)
def test_known_equivalences(f, g):
    assert equivalent(P(f), P(g))
    assert distinguishing_trace(P(f), P(g)) is None


@pytest.mark.parametrize(
    "f, g",
    [
        ("F a & F b", "F (a & b)"),
        ("G (a | b)", "G a | G b"),
        ("X a", "!X !a"),
        ("a U b", "F b"),
        ("F a", "G a"),
        ("a", "closer_a U a"),
    ],
)
def test_known_differences_come_with_a_real_counterexample(f, g):
    f, g = P(f), P(g)
    assert not equivalent(f, g)
    trace = distinguishing_trace(f, g)
    assert trace and accepts(f, list(trace)) != accepts(g, list(trace))


def test_grounded_identities_from_the_spec():
    for name in ("apple", "tree"):
        atom = parse(name)
        assert equivalent(ground(F(atom)), F(atom))
        assert equivalent(ground(G(F(atom))), ground(F(G(atom))))
    assert not equivalent(ground(parse("G apple")), parse("G apple"))


def test_shortest_counterexample():
    assert distinguishing_trace(P("F a & F b"), P("F (a & b)")) in (
        (frozenset({"a"}), frozenset({"b"})),
        (frozenset({"b"}), frozenset({"a"})),
    )
    assert distinguishing_trace(P("X !a"), P("!X a")) == (frozenset(),)


@settings(max_examples=120, deadline=None)
@given(formulas(atoms=("a", "b"), formalism=FULL, max_leaves=4),
       formulas(atoms=("a", "b"), formalism=FULL, max_leaves=4))
def test_equivalence_agrees_with_brute_force(f, g):
    diff = brute_force_difference(f, g, ("a", "b"), max_len=4)
    trace = distinguishing_trace(f, g)
    if trace is None:
        assert diff is None  # equivalent => agree on every short trace
    else:
        assert accepts(f, list(trace)) != accepts(g, list(trace))  # a real counterexample
        if diff is not None:
            assert len(trace) <= len(diff)  # BFS finds a shortest one
    assert equivalent(f, g) is (trace is None)
    assert equivalent(g, f) is equivalent(f, g)


def _rewrite(f: Formula, rng: random.Random) -> Formula:
    """An equivalent formula, by LTL_f laws applied at random places."""
    ch = tuple(_rewrite(c, rng) for c in f.children)
    f = Formula(f.op, ch) if ch else f
    r = rng.random()
    if f.op in ("&", "|") and r < 0.5:
        return Formula(f.op, (ch[1], ch[0]))  # commutativity
    if f.op == "F" and r < 0.3:
        return U(TRUE, ch[0])
    if f.op == "F" and r < 0.6:
        return Or(ch[0], X(f))  # F a = a | X F a
    if f.op == "G" and r < 0.5:
        return Not(F(Not(ch[0])))
    if f.op == "U" and r < 0.5:
        return Or(ch[1], ch[0] & X(f))  # expansion law (strong next)
    if r < 0.1:
        return Not(Not(f))
    if r < 0.15:
        return f & f
    return f


@settings(max_examples=100, deadline=None)
@given(formulas(atoms=("a", "b", "c"), formalism=FULL, max_leaves=6),
       st.randoms(use_true_random=False))
def test_rewrites_are_proved_equivalent(f, rng):
    g = _rewrite(f, rng)
    assert equivalent(f, g), (str(f), str(g), distinguishing_trace(f, g))
    assert equivalent(f, normalize(f))


# ---- reorderings and the search bound --------------------------------------------------


def _conj(fs):
    out = fs[0]
    for f in fs[1:]:
        out = out & f
    return out


def test_reorderings_compare_without_a_product(monkeypatch):
    """``&``/``|`` reorderings (12 ``G F`` terms: minutes before) need no product at all."""
    monkeypatch.setattr(equivalence, "MAX_PRODUCT_TRANSITIONS", 0)
    gf = [G(F(Atom(f"q{i}"))) for i in range(12)]
    assert equivalent(_conj(gf), _conj(gf[::-1]))
    fs = [F(Atom(f"q{i}")) for i in range(12)]
    nested = fs[0] & (fs[1] | fs[2] | fs[2]) & _conj(fs[3:])
    assert equivalent(nested, _conj(fs[3:][::-1]) & ((fs[2] | fs[1]) & fs[0]))
    with pytest.raises(EquivalenceLimitError):  # anything else needs the product
        equivalent(P("F q0"), P("F F q0"))


def test_the_product_search_is_bounded(monkeypatch):
    monkeypatch.setattr(equivalence, "MAX_PRODUCT_TRANSITIONS", 1000)
    gf = [G(F(Atom(f"r{i}"))) for i in range(8)]
    fg = gf[:-1] + [F(G(Atom("r7")))]  # equivalent (both: r7 at the last step), not a reorder
    with pytest.raises(EquivalenceLimitError, match="within 1000 product transitions"):
        equivalent(_conj(gf), _conj(fg))
    assert issubclass(EquivalenceLimitError, ValueError)  # the CLIs' one-line errors
    assert equivalent(P("F r0"), P("F F r0"))  # small pairs stay well inside
