"""Specification mining: every mined formula is first satisfied at the last step of every
trace (by the direct LTL_f semantics, not the DFA), smallest first, and nothing of the
hypothesis space is missed (checked by brute force); mining over the atoms the words name
finds the unvisited side of an "or"."""

import itertools

import pytest

from ltl_torchrl.data import generate
from ltl_torchrl.ltl import Formula, accepts, construction, equivalent, ground, parse
from ltl_torchrl.ltl.mining import JOINS, mine, terms, touched_atoms
from ltl_torchrl.models.lexicon import atom_names, named

A = [set(), {"closer_flag"}, {"flag", "closer_flag"}, {"closer_tree"}, {"tree", "closer_tree"}]
B = [set(), {"closer_tree", "closer_flag"}, {"tree", "closer_tree", "flag"}]


def first_at_end(f: Formula, trace) -> bool:
    g = ground(f)
    return accepts(g, trace) and not any(accepts(g, trace[:k]) for k in range(1, len(trace)))


def brute(traces, max_terms):
    pool = terms(touched_atoms(traces))
    out = set()
    for n in range(1, max_terms + 1):
        for combo in itertools.permutations(pool, n):
            for ops in itertools.product(JOINS, repeat=n - 1):
                f = combo[0]
                for op, t in zip(ops, combo[1:], strict=True):
                    f = Formula(op, (f, t))
                if all(first_at_end(f, t) for t in traces):
                    out.add(f)
    return out


@pytest.mark.parametrize("traces", [[A], [A, B], [B]])
def test_mined_formulas_end_every_trace_smallest_first(traces):
    found = mine(traces, limit=1000)
    assert found and all(first_at_end(f, t) for f in found for t in traces)
    sizes = [f.size for f in found]
    assert sizes == sorted(sizes)
    assert mine(traces, limit=5) == found[:5]


@pytest.mark.parametrize("traces", [[A], [B]])
def test_nothing_of_the_space_is_missed_up_to_two_terms(traces):
    found = set(mine(traces, max_terms=2, limit=100_000))
    missing = [f for f in brute(traces, 2)
               if not any(equivalent(f, g) and f.size == g.size for g in found)]
    assert not missing, [str(f) for f in missing[:5]]


def test_the_truth_is_usually_among_the_mined_formulas():
    ds = generate(num_commands=60, demos=3, seed=5)
    commands = [c for split in ds.splits.values() for c in split]
    hits = [any(equivalent(f, c.parsed) for f in mine([d.trace for d in c.demos], limit=24))
            for c in commands]
    assert sum(hits) / len(hits) >= 0.5, sum(hits)


def test_limits():
    assert mine([]) == [] and mine([A], atoms=[]) == []
    with pytest.raises(ValueError, match="max_terms"):
        mine([A], max_terms=4)
    assert all(f.size <= 5 for f in mine([A], max_size=5, limit=100))
    assert parse("F flag & F tree") in mine([A], limit=100)


def test_cover_mines_the_unvisited_side_of_an_or():
    # A walk to the tree: "go to the tree or the house" means F (tree | house), which the
    # trace's atoms alone cannot say.
    walk = [set(), {"closer_tree"}, {"tree", "closer_tree"}]
    assert not any("house" in f.atoms() for f in mine([walk], limit=1000))
    found = mine([walk], atoms=["house", "tree"], cover=True, limit=1000)
    assert found and all(f.atoms() == {"house", "tree"} for f in found)
    assert any(equivalent(f, parse("F (tree | house)")) for f in found[:8])
    assert all(first_at_end(f, walk) for f in found)
    every = mine([walk], atoms=["house", "tree"], limit=100_000)
    assert mine([walk], atoms=["house", "tree"], cover=True, limit=100_000) == [
        f for f in every if f.atoms() == {"house", "tree"}]


def test_named_atoms_mining_finds_more_truths():
    ds = generate(num_commands=60, demos=3, seed=5)
    commands = [c for split in ds.splits.values() for c in split]
    words = [c.sentence.split() for c in commands]
    names = atom_names(words, [touched_atoms([d.trace for d in c.demos]) for c in commands])
    pairs = [(c, named(x, names)) for c, x in zip(commands, words, strict=True)]
    assert sum(set(n) == c.parsed.atoms() for c, n in pairs) >= 0.9 * len(commands)

    def hits(c, atoms):
        traces = [d.trace for d in c.demos]
        found = mine(traces, limit=16)
        found += mine(traces, atoms, cover=True, limit=16) if atoms else []
        return any(equivalent(f, c.parsed) for f in found)
    plain = sum(hits(c, []) for c in commands)
    assert sum(hits(c, n) for c, n in pairs) >= plain + 0.05 * len(commands), plain


def test_construction_terms_mine_the_order_of_a_walk():
    """Trace ``A`` visits the flag, then the tree: with ``constructions`` the mined formulas
    include ``F (flag & F tree)`` and never the reverse order, and every one still ends the
    trace; without, no formula says the order."""
    found = mine([A], limit=200, constructions=True)
    assert parse("F (flag & F tree)") in found
    assert parse("F (tree & F flag)") not in found
    assert all(first_at_end(f, A) for f in found)
    assert not any(construction(g) for f in mine([A], limit=200) for g in f.subformulas())
    pool = terms(["flag", "tree"], constructions=True)
    assert {str(f) for f in pool} >= {"flag U tree", "tree U flag", "F (tree & F flag)"}
