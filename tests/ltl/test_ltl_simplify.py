"""simplify: each rule's schema is an LTL_f equivalence, and on random formulas the result is
equivalent, never larger, and a fixed point."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from ltl_strategies import formulas

from ltl_torchrl.ltl import FULL, PAPER, equivalent, parse, simplify


def P(text):
    return parse(text, atoms=None)


# (before, after): every rewrite simplify makes, over atoms (so for any formulas in their place)
RULES = [
    ("a & a", "a"),
    ("a | a", "a"),
    ("a & (a | b)", "a"),
    ("a | (a & b)", "a"),
    ("(a | b) & (a | b | c)", "a | b"),
    ("!!a", "a"),
    ("G G a", "G a"),
    ("F F a", "F a"),
    ("G F G a", "G F a"),
    ("F G F a", "F G a"),
    ("G G F a", "G F a"),
    ("a U a", "a"),
    ("a U (a U b)", "a U b"),
    ("(a U b) U b", "a U b"),
    ("F (a U b)", "F b"),
]


@pytest.mark.parametrize("before, after", RULES)
def test_each_rule_is_an_equivalence_and_is_applied(before, after):
    f, g = P(before), P(after)
    assert equivalent(f, g)
    assert simplify(f) is g


@pytest.mark.parametrize("text, expected", [
    ("flag | (apple | apple)", "flag | apple"),
    ("G (apple & apple) & F (tree | (tree & flag))", "G apple & F tree"),
    ("(apple U flag) & apple U flag", "apple U flag"),
    ("F (G (pear U tree))", "F G (pear U tree)"),
    ("G F (pear U tree)", "G F tree"),
    ("a & (b & a)", "a & b"),
])
def test_examples(text, expected):
    assert str(simplify(P(text))) == expected


def test_formulas_without_a_rule_are_returned_as_they_are():
    for text in ("G apple & F flag", "apple U (tree | flag)", "G F apple", "X !a"):
        f = P(text)
        assert simplify(f) is f


def _check(f):
    g = simplify(f)
    assert g.size <= f.size
    assert equivalent(g, f), (str(f), str(g))
    assert simplify(g) is g


@settings(max_examples=300, deadline=None)
@given(formulas(formalism=FULL, max_leaves=8))
def test_random_formulas_full_formalism(f):
    _check(f)


@settings(max_examples=200, deadline=None)
@given(formulas(atoms=("a", "b"), formalism=PAPER, max_leaves=10))
def test_random_formulas_paper_formalism_two_atoms(f):  # two atoms: many repeats to rewrite
    _check(f)
