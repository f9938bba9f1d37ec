"""The DFA contract of docs/design.md: props order, letters, states, acceptance, deadness."""

from __future__ import annotations

import pickle
from collections import deque

import numpy as np
from hypothesis import given, settings
from ltl_strategies import formulas

from ltl_torchrl.ltl import (
    DFA,
    FULL,
    PAPER,
    PROPOSITIONS,
    accepts,
    dfa_for,
    ground,
    parse,
)


def P(text):
    return parse(text, atoms=None)


def test_props_follow_propositions_order_then_sorted_extras():
    f = parse("F (closer_tree U tree) & G (apple | closer_apple)")
    dfa = DFA(f)
    assert dfa.props == ("apple", "tree", "closer_apple", "closer_tree")
    assert dfa.prop_indices == tuple(PROPOSITIONS.index(p) for p in dfa.props)
    g = DFA(P("zeta U (apple & beta)"))
    assert g.props == ("apple", "beta", "zeta") and g.prop_indices == (0, -1, -1)


def test_letters_are_bitmasks_over_props():
    dfa = DFA(parse("F (closer_tree U tree) & G (apple | closer_apple)"))
    assert dfa.letter({"apple", "closer_tree", "pear"}) == 0b1001  # unknown names ignored
    row = [p in {"tree", "closer_apple"} for p in PROPOSITIONS]
    assert dfa.letter_from_vector(row) == 0b0110


def test_dfa_is_shared_per_formula():
    f = P("G F a")
    assert DFA(f) is DFA(f) is dfa_for(f)
    assert DFA(P("G F a")) is DFA(f)


def test_initial_state_reads_nothing():
    dfa = DFA(P("G a"))
    assert dfa.initial == 0 and not dfa.accepting(0)  # the empty trace is not an LTL_f trace
    s = dfa.step(0, 1)
    assert s != 0 and dfa.accepting(s)
    assert dfa.step(s, 1) == s and dfa.dead(dfa.step(s, 0))
    assert dfa.state_formula(0) is P("G a") and dfa.state_formula(s) is P("G a")


def test_step_matches_example_contract():
    dfa = DFA(parse("F apple & G !pear"))
    s = dfa.step(dfa.initial, 0b01)
    assert dfa.accepting(s) and not dfa.dead(s)
    assert dfa.dead(dfa.step(s, 0b10))


def _witnesses(dfa):
    """A shortest letter sequence reaching each state, and the DFA's transitions."""
    dfa.explore()
    k = len(dfa.props)
    prefix = {0: []}
    queue = deque([0])
    while queue:
        s = queue.popleft()
        for letter in range(1 << k):
            t = dfa.step(s, letter)
            if t not in prefix:
                prefix[t] = prefix[s] + [letter]
                queue.append(t)
    return prefix


def _to_sets(dfa, letters):
    return [frozenset(p for j, p in enumerate(dfa.props) if x >> j & 1) for x in letters]


@settings(max_examples=150, deadline=None)
@given(formulas(atoms=("a", "b"), formalism=FULL, max_leaves=6))
def test_dead_is_exact(f):
    """dead(s) iff no continuation from s is accepted (checked by direct evaluation)."""
    dfa = DFA(f)
    prefix = _witnesses(dfa)
    assert set(prefix) == set(range(dfa.num_states))  # explore found every reachable state
    k = len(dfa.props)
    for s, word in prefix.items():
        # shortest continuation to an accepting state, by BFS in the DFA
        best, queue, seen = None, deque([(s, [])]), {s}
        while queue and best is None:
            t, cont = queue.popleft()
            if dfa.accepting(t) and (t != 0):
                best = cont
                break
            for letter in range(1 << k):
                u = dfa.step(t, letter)
                if u not in seen:
                    seen.add(u)
                    queue.append((u, cont + [letter]))
        if best is None:
            assert dfa.dead(s)
            for extra in range(3):  # and direct evaluation agrees on short continuations
                for cont in range(1 << (k * extra)):
                    letters = word + [(cont >> (k * i)) & ((1 << k) - 1) for i in range(extra)]
                    if letters:
                        assert not accepts(f, _to_sets(dfa, letters))
        else:
            assert not dfa.dead(s)
            assert accepts(f, _to_sets(dfa, word + best))


@settings(max_examples=100, deadline=None)
@given(formulas(atoms=("a", "b", "c"), formalism=PAPER, max_leaves=6))
def test_positive_fragment_dead_means_false(f):
    dfa = DFA(f).explore()
    for s in range(dfa.num_states):
        assert dfa.dead(s) == (str(dfa.state_formula(s)) == "false")


@settings(max_examples=60, deadline=None)
@given(formulas(atoms=("a", "b", "c"), formalism=FULL, max_leaves=6))
def test_tables_and_trees_match_step(f):
    dfa = DFA(f)
    nxt, acc, dead = dfa.tables()
    k = len(dfa.props)
    assert nxt.shape == (dfa.num_states, 1 << k)
    for s in range(dfa.num_states):
        assert acc[s] == dfa.accepting(s) and dead[s] == dfa.dead(s)
        tree = dfa.tree(s)
        for letter in range(1 << k):
            assert nxt[s, letter] == dfa.step(s, letter)
            t = tree
            while isinstance(t, tuple):
                t = t[3] if letter & t[1] else t[2]
            assert t == nxt[s, letter]
        assert dfa.successors(s) == set(nxt[s].tolist())
        for p in dfa.props:  # props outside state_atoms never change the successor
            if p not in dfa.state_atoms(s):
                bit = dfa.props.index(p)
                assert np.array_equal(nxt[s], nxt[s, np.arange(1 << k) ^ (1 << bit)])


def test_grounded_twelve_propositions_explore_quickly():
    f = ground(parse("F (tree & flag & apple) & (F pear | F house) & F orange & G F tree"))
    dfa = DFA(f).explore()
    assert len(dfa.props) == 12
    nxt, acc, _ = dfa.tables()
    assert nxt.shape[1] == 4096 and acc.any()


def test_run_letters_reports_each_prefix():
    dfa = DFA(P("F a & F b"))
    a, b = 1 << dfa.props.index("a"), 1 << dfa.props.index("b")
    assert dfa.run_letters([0, a, 0, b, 0]) == [False, False, False, True, True]


def test_letters_from_array_matches_letter_from_vector():
    dfa = DFA(P("F (closer_tree U tree) & G (apple | zeta)"))
    rng = np.random.default_rng(0)
    rows = rng.random((32, len(PROPOSITIONS))) < 0.5
    letters = dfa.letters_from_array(rows)
    assert letters.shape == (32,)
    assert letters.tolist() == [dfa.letter_from_vector(r) for r in rows]


def test_constant_formulas():
    t, f = DFA(P("true")), DFA(P("false"))
    assert t.props == () and t.accepting(t.step(0, 0)) and not t.dead(0)
    assert f.dead(0) and not f.accepting(f.step(0, 0))
    nxt, acc, dead = t.tables()
    assert nxt.shape == (2, 1) and acc.tolist() == [False, True] and not dead.any()


def test_pickled_dfa_is_the_shared_one():
    dfa = DFA(P("G (a U b)"))
    dfa.step(0, 1)
    assert pickle.loads(pickle.dumps(dfa)) is dfa
