"""One-edit neighbours of a formula (the IML memory's local search): the moves, their limits,
and that every join can be undone by a drop."""

from __future__ import annotations

from hypothesis import given, settings
from ltl_strategies import ABC, formulas

from ltl_torchrl.ltl import PAPER, neighbours
from ltl_torchrl.ltl import parse as _parse


def parse(text):
    return _parse(text, atoms=None)


def test_neighbours_name_one_more_object_or_one_fewer():
    got = {str(g) for g in neighbours(parse("a | b"), ABC, joins=("|",))}
    joins = {"a | b | c"}  # c, the atom not named, at the root
    drops = {"a", "b"}
    renames = {"c | b", "a | c"}
    assert got == {str(parse(s)) for s in joins | drops | renames}
    # every atom named: only drops are left
    assert set(neighbours(parse("a | b | c"), ABC)) == {parse(s) for s in
                                                         ("a | b", "c", "a | c", "b | c")}


def test_max_size_and_joins_limit_the_moves():
    f = parse("G (a | b)")
    assert all(g.size <= f.size for g in neighbours(f, ABC, max_size=f.size))
    assert not any("&" in g.rpn() for g in neighbours(f, ABC, joins=("|",)))
    assert any("&" in g.rpn() for g in neighbours(f, ABC))
    assert neighbours(parse("a"), ["a"], joins=()) == []


@settings(max_examples=60, deadline=None)
@given(formulas(formalism=PAPER, max_leaves=5))
def test_every_join_and_rename_names_one_new_atom_and_a_drop_undoes_a_join(f):
    n = neighbours(f, ABC)
    assert f not in n and len(set(n)) == len(n)
    for g in n:
        assert g.size <= f.size + 2
        if g.size > f.size:  # a join at the root names a new atom; dropping it undoes it
            assert g.children[0] is f
            assert len(g.atoms() - f.atoms()) == 1 and f in neighbours(g, ABC)
        elif g.size == f.size:  # a rename names a new atom in place of one occurrence
            assert len(g.atoms() - f.atoms()) == 1
