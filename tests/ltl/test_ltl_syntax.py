"""Formula nodes, printing and parsing: round trips, precedence, and error positions."""

from __future__ import annotations

import copy
import gc
import pickle
import re
import weakref

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from ltl_strategies import formulas

from ltl_torchrl.ltl import (
    BASE_ATOMS,
    FALSE,
    FULL,
    MAX_FORMULA_SIZE,
    PAPER,
    PROPOSITIONS,
    TRUE,
    And,
    Atom,
    F,
    Formalism,
    Formula,
    G,
    LTLSyntaxError,
    Not,
    Or,
    U,
    X,
    from_rpn,
    parse,
)
from ltl_torchrl.ltl.formula import _TABLE


def P(text: str) -> Formula:
    return parse(text, atoms=None)


a, b, c = Atom("a"), Atom("b"), Atom("c")


# ---- nodes ---------------------------------------------------------------------------
def test_interning_makes_equal_trees_identical():
    assert P("G (a | b) & F c") is And(G(Or(a, b)), F(c))
    assert Formula("&", [a, b]) is And(a, b)
    assert hash(And(a, b)) == hash(P("a & b"))
    assert And(a, b) != And(b, a)


def test_nodes_are_immutable_and_survive_pickle_and_copy():
    f = P("G (a U !b)")
    with pytest.raises(AttributeError):
        f.op = "F"
    assert pickle.loads(pickle.dumps(f)) is f
    assert copy.copy(f) is f and copy.deepcopy(f) is f


def test_interning_table_is_weak():
    f = Formula("unique_atom_for_gc_test")
    key = ("unique_atom_for_gc_test", ())
    assert key in _TABLE
    ref = weakref.ref(f)
    del f
    gc.collect()
    assert ref() is None and key not in _TABLE


def test_constructor_validates_arity_and_types():
    with pytest.raises(ValueError):
        Formula("&", (a,))
    with pytest.raises(ValueError):
        Formula("a", (b,))
    with pytest.raises(TypeError):
        Formula("G", ("a",))


def test_rpn_size_atoms_depth():
    f = parse("G (apple | tree) & F flag")
    assert str(f) == "G (apple | tree) & F flag"
    assert f.rpn() == ["apple", "tree", "|", "G", "flag", "F", "&"]
    assert f.size == len(f.rpn()) == 7
    assert f.atoms() == {"apple", "tree", "flag"}
    assert f.depth() == 4
    assert TRUE.atoms() == frozenset() and TRUE.is_constant and not TRUE.is_atom
    assert a.is_atom and not f.is_propositional() and P("a & !b").is_propositional()


def test_pretty_uses_symbols_and_parses_back():
    f = P("G (a | b) & F !c U X a")
    assert f.pretty() == "□(a ∨ b) ∧ ◇¬c U ○a"
    assert P(f.pretty()) is f


def test_sugar_operators():
    assert (a & b) is And(a, b) and (a | b) is Or(a, b) and ~a is Not(a)


# ---- precedence ----------------------------------------------------------------------
@pytest.mark.parametrize(
    "text, tree",
    [
        ("a U b U c", U(a, U(b, c))),
        ("(a U b) U c", U(U(a, b), c)),
        ("a & b | c", Or(And(a, b), c)),
        ("a | b & c", Or(a, And(b, c))),
        ("a & b & c", And(And(a, b), c)),
        ("a | b | c", Or(Or(a, b), c)),
        ("G a & F b", And(G(a), F(b))),
        ("G a U b", U(G(a), b)),
        ("a U b & c", And(U(a, b), c)),
        ("!a U b", U(Not(a), b)),
        ("X !G a", X(Not(G(a)))),
        ("a & (b | c)", And(a, Or(b, c))),
    ],
)
def test_precedence(text, tree):
    assert P(text) is tree


@pytest.mark.parametrize(
    "tree, text",
    [
        (And(a, And(b, c)), "a & (b & c)"),
        (Or(a, Or(b, c)), "a | (b | c)"),
        (U(U(a, b), c), "(a U b) U c"),
        (U(a, U(b, c)), "a U b U c"),
        (And(Or(a, b), c), "(a | b) & c"),
        (G(U(a, b)), "G (a U b)"),
        (Not(And(a, b)), "!(a & b)"),
        (F(G(Not(a))), "F G !a"),
        (Or(TRUE, FALSE), "true | false"),
    ],
)
def test_minimal_parentheses(tree, text):
    assert str(tree) == text


@settings(max_examples=300, deadline=None)
@given(formulas(formalism=FULL, max_leaves=8, constants=True))
def test_print_parse_round_trip(f):
    assert P(str(f)) is f
    assert P(f.pretty()) is f


@settings(max_examples=300, deadline=None)
@given(formulas(formalism=FULL, max_leaves=8, constants=True))
def test_rpn_round_trip(f):
    assert from_rpn(f.rpn(), atoms=None) is f
    assert len(f.rpn()) == f.size


# ---- parser options ------------------------------------------------------------------
def test_default_atoms_are_propositions():
    assert parse("F closer_apple & G house").atoms() == {"closer_apple", "house"}
    with pytest.raises(LTLSyntaxError, match="unknown atom 'a'"):
        parse("F a")
    with pytest.raises(LTLSyntaxError, match="unknown atom 'closer_apple' at column 3"):
        parse("F closer_apple", atoms=BASE_ATOMS)
    assert parse("F apple", atoms=BASE_ATOMS) is F(Atom("apple"))
    assert set(PROPOSITIONS) >= set(BASE_ATOMS)


def test_formalism_gates_negation_and_next():
    assert parse("!apple & X tree") is And(Not(Atom("apple")), X(Atom("tree")))  # no formalism
    with pytest.raises(LTLSyntaxError, match="'!' is not enabled"):
        parse("F !apple", formalism=PAPER)
    with pytest.raises(LTLSyntaxError, match="'X' is not enabled"):
        parse("G X apple", formalism=Formalism(negation=True))
    assert parse("G X apple", formalism=Formalism(next=True)) is G(X(Atom("apple")))
    assert parse("!apple", formalism=FULL) is Not(Atom("apple"))
    with pytest.raises(LTLSyntaxError, match="token 1"):
        from_rpn(["apple", "!"], formalism=PAPER)


def test_alternative_spellings():
    assert P("~a && b || c") is P("!a & b | c")
    assert P("G(a|b)&F c") is P("G (a | b) & F c")
    assert P("□◇a") is P("G F a")


# ---- errors --------------------------------------------------------------------------
@pytest.mark.parametrize(
    "text, position, fragment",
    [
        ("", 0, "empty formula"),
        ("   ", 0, "empty formula"),
        ("G (apple | tree))", 16, "unexpected ')' at column 17"),
        ("G (apple | tree", 15, "expected ')' closing column 3"),
        ("((apple)", 8, "expected ')' closing column 1"),
        ("apple &", 7, "operand of '&' missing"),
        ("& apple", 0, "unexpected '&' at column 1"),
        ("apple | & tree", 8, "operand of '|' missing"),
        ("G", 1, "operand of 'G' missing"),
        ("F ()", 3, "unexpected ')'"),
        ("apple tree", 6, "unexpected atom 'tree' at column 7"),
        ("apple $ tree", 6, "unknown character '$' at column 7"),
        ("F banana", 2, "unknown atom 'banana' at column 3"),
        ("GF apple", 0, "separate operators with spaces"),
        ("apple U", 7, "operand of 'U' missing"),
    ],
)
def test_parse_errors_name_the_position(text, position, fragment):
    with pytest.raises(LTLSyntaxError) as info:
        parse(text)
    err = info.value
    assert isinstance(err, ValueError)
    assert err.position == position
    assert fragment in str(err)
    assert f'"{text}"' in str(err)
    caret_line = str(err).splitlines()[-1]
    assert caret_line.index("^") - 4 == position  # caret under the fault


@pytest.mark.parametrize(
    "tokens, position, fragment",
    [
        ([], 0, "empty token sequence"),
        (["&"], 0, "needs 2 operand(s), stack has 0"),
        (["a", "&"], 1, "needs 2 operand(s), stack has 1"),
        (["G"], 0, "needs 1 operand(s)"),
        (["a", "b"], 2, "2 operands left"),
        (["a", "(", "|"], 1, "unknown token '('"),
        (["a", ""], 1, "unknown token"),
    ],
)
def test_from_rpn_errors(tokens, position, fragment):
    with pytest.raises(LTLSyntaxError) as info:
        from_rpn(tokens, atoms=None)
    assert info.value.position == position
    assert fragment in str(info.value)


def test_from_rpn_atom_restriction():
    with pytest.raises(LTLSyntaxError, match="unknown atom 'x' at token 0"):
        from_rpn(["x", "F"])  # default: PROPOSITIONS, like parse
    with pytest.raises(LTLSyntaxError, match="unknown atom 'closer_tree' at token 1"):
        from_rpn(["tree", "closer_tree", "U"], atoms=BASE_ATOMS)
    assert from_rpn(["closer_tree", "tree", "U"]) is U(Atom("closer_tree"), Atom("tree"))
    assert from_rpn(["x", "F"], atoms=None) is F(Atom("x"))
    assert from_rpn(["true", "F"], atoms=BASE_ATOMS) is F(TRUE)


@settings(max_examples=200, deadline=None)
@given(st.text(alphabet="ab()&|!GFXU ", max_size=12))
def test_parse_either_succeeds_consistently_or_raises_syntax_error(text):
    try:
        f = P(text)
    except LTLSyntaxError as e:
        assert 0 <= e.position <= len(text)
    else:
        assert P(str(f)) is f


# ---- size limit ------------------------------------------------------------------------


@pytest.mark.parametrize("text, words", [
    ("(" * 600 + "a" + ")" * 600, "parentheses nested more than 128 deep at column 129"),
    ("(" * 494 + "a" + ")" * 494, "parentheses nested more than 128 deep"),
    ("G " * 700 + "a", "longer than 128 symbols"),
    ("a U " * 700 + "a", "longer than 128 symbols"),
    (" & ".join(["a"] * 5000), "longer than 128 symbols (the symbol at column 257"),
])
def test_long_or_deep_formulas_are_one_syntax_error(text, words):
    """Past MAX_FORMULA_SIZE, parse gives one short LTLSyntaxError, never a RecursionError."""
    with pytest.raises(LTLSyntaxError, match=re.escape(words)) as info:
        P(text)
    assert "\n" not in str(info.value)  # the long text is not echoed


def test_formulas_at_the_size_limit_work_everywhere():
    """The deepest formulas the limit lets through print, ground, evaluate and round-trip."""
    from ltl_torchrl.ltl import accepts, accepts_cached, ground

    assert MAX_FORMULA_SIZE == 128
    half = (MAX_FORMULA_SIZE - 1) // 2
    for text in ("G " * (MAX_FORMULA_SIZE - 1) + "apple", " & ".join(["apple"] * (half + 1)),
                 " U ".join(["apple"] * (half + 1)), "(" * MAX_FORMULA_SIZE + "apple"
                 + ")" * MAX_FORMULA_SIZE):
        f = parse(text)
        g = ground(f)
        assert parse(str(f)) is f and from_rpn(f.rpn()) is f and str(g).count("closer_apple")
        assert accepts(g, [{"apple"}]) == accepts_cached(g, [{"apple"}])
    with pytest.raises(LTLSyntaxError, match="longer than 128 symbols"):
        from_rpn(["apple"] * 5000 + ["&"] * 4999)
