"""Random formula samplers: class shapes, size bounds, operator sets, determinism."""

from __future__ import annotations

import random

import pytest

from ltl_torchrl.ltl import (
    BASE_ATOMS,
    CLASSES,
    CONSTRUCTIONS,
    FULL,
    PAPER,
    Formalism,
    construction,
    parse,
    safety,
    sample_construction,
    sample_formula,
    sample_general,
    sample_mixed,
    sample_prop,
    syntactic_class,
)


def _components(f):
    if f.op in ("&", "|"):
        return _components(f.children[0]) + _components(f.children[1])
    return [f]


@pytest.mark.parametrize("cls", CLASSES)
def test_class_samplers_have_the_class_shape(cls):
    rng = random.Random(0)
    prefixes = {"safety": ["G"], "guarantee": ["F"], "recurrence": ["G", "F"],
                "persistence": ["F", "G"]}
    seen_multi = False
    for _ in range(300):
        f = sample_formula(cls, rng)
        assert syntactic_class(f) == cls
        parts = _components(f)
        seen_multi |= len(parts) > 1
        kinds = set()
        for part in parts:
            ops, p = [], part
            while not p.is_propositional():
                ops.append(p.op)
                p = p.children[0]
            assert ops in prefixes.values(), str(part)
            kinds.add(next(k for k, pre in prefixes.items() if pre == ops))
            assert p.atoms() <= set(BASE_ATOMS)
            assert "!" not in p.rpn()  # negation is off by default
        if cls == "obligation":
            assert kinds == {"safety", "guarantee"}
        elif cls == "reactivity":
            assert kinds == {"recurrence", "persistence"}
        else:
            assert kinds == {cls}
    assert seen_multi  # combinations do occur


@pytest.mark.parametrize("cls", CLASSES)
@pytest.mark.parametrize("max_size", [7, 9, 12, 20])
def test_class_samplers_respect_size_bound(cls, max_size):
    rng = random.Random(max_size)
    for _ in range(200):
        f = sample_formula(cls, rng, max_size=max_size, max_atoms=4, p_more=0.6,
                           formalism=FULL)
        assert f.size <= max_size
        assert syntactic_class(f) == cls


def test_too_small_bound_raises():
    with pytest.raises(ValueError, match="reactivity"):
        sample_formula("reactivity", random.Random(0), max_size=6)
    with pytest.raises(ValueError, match="unknown class"):
        sample_formula("liveness", random.Random(0))
    assert sample_formula("safety", random.Random(0), max_size=2).size == 2


def test_negation_only_when_enabled():
    rng = random.Random(3)
    with_neg = [sample_formula("guarantee", rng, formalism=Formalism(negation=True), max_atoms=3)
                for _ in range(200)]
    assert any("!" in f.rpn() for f in with_neg)
    assert all("X" not in f.rpn() for f in with_neg)
    props = [sample_prop(rng, max_atoms=3) for _ in range(100)]
    assert all(p.is_propositional() and "!" not in p.rpn() for p in props)
    assert max(len(p.atoms()) for p in props) > 1


def test_samplers_are_deterministic_per_seed():
    def draw(seed):
        rng = random.Random(seed)
        return [str(sample_formula(c, rng)) for c in CLASSES] + [
            str(sample_general(rng, 12, formalism=FULL)) for _ in range(5)]

    assert draw(7) == draw(7)
    assert draw(7) != draw(8)
    assert str(safety(random.Random(1))) == str(sample_formula("safety", random.Random(1)))


def test_general_sampler_sizes_and_operators():
    rng = random.Random(0)
    sizes = set()
    for _ in range(500):
        f = sample_general(rng, 15, min_size=4)
        assert 4 <= f.size <= 15
        assert set(f.rpn()) <= set(BASE_ATOMS) | set(PAPER.operators)
        sizes.add(f.size)
    assert sizes == set(range(4, 16))
    ops = set()
    for _ in range(300):
        ops |= set(sample_general(rng, 10, formalism=FULL, atoms=("a",)).rpn())
    assert ops == {"a", "G", "F", "X", "!", "U", "&", "|"}
    with pytest.raises(ValueError):
        sample_general(rng, 3, min_size=4)


def test_mixed_sampler_follows_weights():
    rng = random.Random(0)
    got = [sample_mixed(rng, weights={"safety": 1.0, "recurrence": 3.0})[0] for _ in range(400)]
    assert set(got) == {"safety", "recurrence"}
    assert 200 < got.count("recurrence") < 360


@pytest.mark.parametrize(
    "text, cls",
    [
        ("G apple", "safety"),
        ("G (apple | tree) & G flag", "safety"),
        ("F apple | F (tree & flag)", "guarantee"),
        ("G apple & F tree", "obligation"),
        ("G F apple", "recurrence"),
        ("F G apple & F G tree", "persistence"),
        ("G F apple | F G tree", "reactivity"),
        ("G apple & G F tree", None),
        ("apple U tree", None),
        ("G G apple", None),
        ("apple", None),
    ],
)
def test_syntactic_class(text, cls):
    assert syntactic_class(parse(text)) == cls


@pytest.mark.parametrize("name", CONSTRUCTIONS)
def test_construction_samplers_have_their_shape(name):
    rng = random.Random(5)
    formulas = [sample_construction(name, rng) for _ in range(200)]
    assert all(construction(f) == name for f in formulas)
    if name == "avoid":  # an obligation of a goal and what never to meet, none of it shared
        assert all(syntactic_class(f) == "obligation" for f in formulas)
        pairs = [sorted(f.children, key=lambda c: c.op) for f in formulas]  # F goal, G ! bad
        assert all(not g.atoms() & b.atoms() for g, b in pairs)
        bads = [b for _, b in pairs]
        assert {len(b.atoms()) for b in bads} == {1, 2}
    else:
        assert all(syntactic_class(f) is None for f in formulas)  # beyond the six classes
    if name == "sequence":  # two steps, sometimes three
        depths = {str(f).count("F") for f in formulas}
        assert depths == {2, 3}
    with pytest.raises(ValueError, match="unknown construction"):
        sample_construction("before", rng)


@pytest.mark.parametrize("text, name", [
    ("F (tree & F apple)", "sequence"), ("F ((apple | pear) & F (house & F tree))", "sequence"),
    ("tree U apple", "until"), ("(apple | tree) U flag", "until"), ("F tree", None),
    ("F (F apple & tree)", None), ("F apple & tree U pear", None), ("F (tree & G apple)", None),
    ("G apple U flag", None), ("F apple & G !tree", "avoid"),
    ("G !(tree | flag) & F pear", "avoid"),
    ("G !tree", "avoid"), ("F apple & G tree", None), ("G ! F tree", None),
    ("F G apple & G !tree", None),
])
def test_construction_recognises_only_the_shapes(text, name):
    assert construction(parse(text)) == name
