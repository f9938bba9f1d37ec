"""LTL_f semantics: direct evaluation, grounding, progression and the DFA must all agree."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from ltl_strategies import ABC, formulas, traces

from ltl_torchrl.ltl import (
    DFA,
    FALSE,
    FULL,
    PAPER,
    TRUE,
    accepts,
    accepts_cached,
    final,
    ground,
    normalize,
    parse,
    progress,
)


def P(text):
    return parse(text, atoms=None)


E = frozenset()


@pytest.mark.parametrize(
    "text, trace, expected",
    [
        ("a", [{"a"}, E], True),
        ("a", [E, {"a"}], False),
        ("X a", [{"a"}], False),  # strong next: no next step
        ("X a", [E, {"a"}], True),
        ("!X a", [{"a"}], True),  # ... so its negation is the weak next
        ("X true", [E], False),
        ("X true", [E, E], True),
        ("G a", [{"a"}], True),
        ("G a", [{"a"}, E], False),
        ("F a", [E, E, {"a"}], True),
        ("F a", [E, E], False),
        ("a U b", [{"a"}, {"a"}], False),
        ("a U b", [{"a"}, {"b"}], True),
        ("a U b", [{"b"}], True),
        ("a U b", [E, {"b"}], False),
        ("G F a", [{"a"}, E], False),  # LTL_f: "a at the last step"
        ("G F a", [E, {"a"}], True),
        ("F G a", [E, {"a"}], True),
        ("F G a", [{"a"}, E], False),
        ("G (a | b) & F c", [{"a"}, {"b", "c"}], True),
        ("G (a | b) & F c", [{"a"}, {"c"}], False),
        ("true", [E], True),
        ("false", [{"a"}], False),
    ],
)
def test_direct_evaluation_known_cases(text, trace, expected):
    f = P(text)
    assert accepts(f, trace) is expected
    assert DFA(f).accepts([frozenset(s) for s in trace]) is expected
    assert DFA(f).accepts([set(s) for s in trace]) is expected  # unhashable steps work too


def test_empty_trace_is_rejected():
    with pytest.raises(ValueError):
        accepts(P("G a"), [])
    with pytest.raises(ValueError):
        DFA(P("G a")).accepts([])


@pytest.mark.parametrize("trace, words", [
    (["pineapple"], "trace step 0 is 'pineapple'"),  # no substring test
    ("apple", "not the str 'apple'"),  # no per-character steps
    ([{"pear"}, None], "trace step 1 is None"),
    ([{1}], "a step is a set of proposition names"),
])
def test_steps_must_be_collections_of_names(trace, words):
    f = P("F apple")
    with pytest.raises(TypeError, match=words):
        accepts(f, trace)
    with pytest.raises(TypeError, match="not the str" if isinstance(trace, str) else "a step is"):
        accepts_cached(f, trace)
    assert accepts(f, [("pear",), ["apple"]]) and accepts_cached(f, [("pear",), ["apple"]])


def test_ground_replaces_base_atoms_only():
    f = parse("G (apple | tree) & F (flag & closer_pear)")
    assert str(ground(f)) == (
        "G (closer_apple U apple | closer_tree U tree) & F (closer_flag U flag & closer_pear)"
    )
    assert ground(P("a U b")) is P("a U b")


def test_grounded_atom_semantics():
    g = ground(parse("F apple"))
    assert not accepts(g, [{"closer_apple"}])
    assert accepts(g, [{"closer_apple"}, {"apple"}])
    assert accepts(g, [E, {"apple"}])  # F (c U p) only needs p eventually
    h = ground(parse("apple"))  # but a bare grounded atom needs closer until p
    assert not accepts(h, [E, {"apple"}])
    assert accepts(h, [{"closer_apple"}, {"apple"}])


def test_final_is_empty_suffix_truth():
    assert final(P("G a")) and not final(P("F a")) and not final(P("a U b"))
    assert not final(P("X a")) and final(P("!X a")) and not final(P("a"))
    assert final(P("G a & !F b")) and final(TRUE) and not final(FALSE)


def _by_progression(f, trace):
    s = f
    for sigma in trace:
        s = progress(s, sigma)
    return final(s)


@settings(max_examples=400, deadline=None)
@given(formulas(formalism=FULL, max_leaves=7, constants=True), traces(ABC, max_len=6))
def test_progression_and_dfa_agree_with_direct_evaluation(f, trace):
    expected = accepts(f, trace)
    assert _by_progression(f, trace) is expected
    assert DFA(f).accepts(trace) is expected
    assert accepts_cached(f, trace) is expected
    prefixes = [accepts(f, trace[: i + 1]) for i in range(len(trace))]
    assert DFA(f).run(trace) == prefixes


@settings(max_examples=200, deadline=None)
@given(formulas(atoms=("apple", "tree"), formalism=PAPER, max_leaves=5),
       traces(("apple", "tree", "closer_apple", "closer_tree"), max_len=8))
def test_grounded_paper_formulas_agree(f, trace):
    g = ground(f)
    assert DFA(g).accepts(trace) is accepts(g, trace)
    assert DFA(g).run(trace) == [accepts(g, trace[: i + 1]) for i in range(len(trace))]


@settings(max_examples=200, deadline=None)
@given(formulas(formalism=FULL, max_leaves=7), st.frozensets(st.sampled_from(ABC)),
       traces(ABC, max_len=4))
def test_progress_is_one_letter_of_the_trace(f, sigma, rest):
    """sigma·w satisfies f  iff  w satisfies progress(f, sigma)  (w non-empty)."""
    assert accepts(progress(f, sigma), rest) is accepts(f, [sigma] + rest)
    assert final(progress(f, sigma)) is accepts(f, [sigma])


@settings(max_examples=200, deadline=None)
@given(formulas(formalism=FULL, max_leaves=7), traces(ABC, max_len=5))
def test_normalize_preserves_meaning(f, trace):
    assert accepts(normalize(f), trace) is accepts(f, trace)


def test_progression_simplifies_equal_obligations_to_one_node():
    f = P("G F a & G F a")
    s1 = progress(f, set())
    assert str(s1) == "F a & G F a"
    assert progress(s1, set()) is s1  # idempotent/absorbed: no growth
    assert progress(P("F a | F a & G b"), set()) is P("F a")  # absorption
    assert progress(P("F a"), {"a"}) is TRUE
    assert progress(P("G a"), set()) is FALSE
    assert progress(P("b & F a"), {"a"}) is FALSE
