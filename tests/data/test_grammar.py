"""The synchronous grammars: Appendix A coverage, hand-checked readings, switches, statistics."""

import random
import statistics
from collections import Counter

import pytest

from ltl_torchrl.data.grammar import (
    MACHINE_GRAMMAR,
    OPEN_GRAMMAR,
    Grammar,
    load_grammar,
    tokenize,
)
from ltl_torchrl.ltl import BASE_ATOMS, CLASSES, PAPER_CLASS_COUNTS, parse, syntactic_class

GRAMMARS = {"machine": MACHINE_GRAMMAR, "open": OPEN_GRAMMAR}


def canon(text):
    return str(parse(text))


def only_reading(grammar, sentence, negation=False):
    readings = grammar.interpret(sentence, negation=negation)
    assert len(readings) == 1, (sentence, readings)
    return next(iter(readings))


def test_tokenize_splits_commas_and_drops_other_punctuation():
    assert tokenize("At all times, possess the pear.") == [
        "at", "all", "times", ",", "possess", "the", "pear"]  # fmt: skip
    assert tokenize("don't  grab the apple!") == ["don't", "grab", "the", "apple"]


def test_machine_grammar_is_appendix_a():
    per_lhs = Counter(p.lhs for p in MACHINE_GRAMMAR.productions(negation=True))
    assert per_lhs == {
        "BinOp": 2, "UOp": 2, "Item": 3, "Landmark": 3, "Predicate": 6, "P": 4, "S": 6,
        "SPrefix": 2, "SSuffix": 3, "Safety": 3, "GPrefix": 2, "NotPredicate": 1,
        "Guarantee": 4, "Obligation": 3, "Recurrence": 2, "Persistence": 2, "Reactivity": 3,
    }  # fmt: skip
    keys = {p.key for p in MACHINE_GRAMMAR.productions(negation=True)}
    assert {
        "Predicate -> hold the <Item>", "SPrefix -> at all times ,", "SSuffix -> all the time",
        "Guarantee -> guarantee that you <NotPredicate>", "UOp -> you should not",
        "Recurrence -> eventually , <P> and do this repeatedly",
        "Persistence -> at some point , start to <P> and keep doing it",
        "Reactivity -> <Reactivity> <BinOp> <Persistence>",
    } <= keys  # fmt: skip
    # without the switch the negation productions (UOp, NotPredicate and their users) are gone
    off = {p.lhs for p in MACHINE_GRAMMAR.productions()}
    assert "UOp" not in off and "NotPredicate" not in off
    assert len(MACHINE_GRAMMAR.productions()) == 51 - 6


@pytest.mark.parametrize("name", ["machine", "open"])
@pytest.mark.parametrize("negation", [False, True])
def test_every_production_is_reachable(name, negation):
    grammar = GRAMMARS[name]
    want = {p.key for p in grammar.productions(negation)}
    rng, seen = random.Random(0), set()
    for i in range(8000):
        seen.update(
            grammar.sample(rng, cls=CLASSES[i % 6], negation=negation, max_depth=3).derivation
        )
        if seen >= want:
            break
    assert want - seen == set()


APPENDIX_B = [  # paper Appendix B, grammar-generated inputs and their targets
    (
        "eventually, be around the tree or go to the flag and do this repeatedly",
        "G F (tree | flag)",
        "recurrence",
    ),
    (
        "at some point, start to be around the house and go to the flag and keep doing it",
        "F G (house & flag)",
        "persistence",
    ),
    (
        "at all times, possess the pear or be around the house and guarantee that you will go to "
        "the tree",
        "G (pear | house) & F tree",
        "obligation",
    ),
    (
        "at some point, start to be around the house and possess the orange and keep doing it",
        "F G (house & orange)",
        "persistence",
    ),
]
MACHINE_EXAMPLES = APPENDIX_B + [
    ("always hold the apple", "G apple", "safety"),
    ("be near the house forever", "G house", "safety"),
    ("take the pear all the time or always go to the flag", "G pear | G flag", "safety"),
    ("eventually go to the tree", "F tree", "guarantee"),
    ("guarantee that you will hold the orange", "F orange", "guarantee"),
    ("at some point be around the flag and take the apple", "F (flag & apple)", "guarantee"),
    ("always hold the apple and eventually go to the tree", "G apple & F tree", "obligation"),
    ("eventually, take the pear and do this repeatedly", "G F pear", "recurrence"),
    ("at some point, start to be near the house and keep doing it", "F G house", "persistence"),
    (
        "eventually, hold the apple and do this repeatedly and at some point, start to go to the "
        "flag and keep doing it",
        "G F apple & F G flag",
        "reactivity",
    ),
]


@pytest.mark.parametrize("sentence,formula,cls", MACHINE_EXAMPLES)
def test_machine_examples(sentence, formula, cls):
    assert only_reading(MACHINE_GRAMMAR, sentence) == (canon(formula), cls)


OPEN_EXAMPLES = [
    ("always carry the red fruit", "G apple", "safety"),
    ("never stop holding the tangerine", "G orange", "safety"),
    ("either grab the apple or visit the banner at all times", "G (apple | flag)", "safety"),
    ("the crisp apple must always be in your hands", "G apple", "safety"),
    ("sooner or later, approach the oak", "F tree", "guarantee"),
    ("the cottage should be visited", "F house", "guarantee"),
    (
        "get your hands on the pear as well as stand next to the tree at some point",
        "F (pear & tree)",
        "guarantee",
    ),
    ("first grab the apple, then visit the house", "F (apple & F house)", "guarantee"),
    (
        "first pick up the clementine, then head to the flagpole, and finally stand by the oak",
        "F (orange & F (flag & F tree))",
        "guarantee",
    ),
    ("hold the tangerine until you reach the banner", "orange U flag", "guarantee"),
    ("keep carrying the ripe pear until you get to the cabin", "pear U house", "guarantee"),
    (
        "visit the cottage at some point, while carrying the pear the whole time",
        "F house & G pear",
        "obligation",
    ),
    ("visit the home over and over", "G F house", "recurrence"),
    ("keep coming back to the pine tree", "G F tree", "recurrence"),
    ("from some point on, hold the orange", "F G orange", "persistence"),
    ("end up standing by the flag", "F G flag", "persistence"),
    (
        "keep returning to the hut, but end up carrying the juicy pear",
        "G F house & F G pear",
        "reactivity",
    ),
]


@pytest.mark.parametrize("sentence,formula,cls", OPEN_EXAMPLES)
def test_open_examples(sentence, formula, cls):
    assert only_reading(OPEN_GRAMMAR, sentence) == (canon(formula), cls)


@pytest.mark.parametrize("grammar,sentence,formula", [
    (MACHINE_GRAMMAR, "guarantee that you do not hold the apple", "F !apple"),
    (MACHINE_GRAMMAR, "always you should not go to the tree", "G !tree"),
    (OPEN_GRAMMAR, "never visit the cottage", "G !house"),
    (OPEN_GRAMMAR, "avoid grabbing the pear", "G !pear"),
    (OPEN_GRAMMAR, "don't ever go to the flag", "G !flag"),
    (OPEN_GRAMMAR, "steer clear of the oak, and also eventually get the apple",
     "G !tree & F apple"),
    (OPEN_GRAMMAR, "go to the flag at some point without ever going to the house",
     "F flag & G !house"),
    (OPEN_GRAMMAR, "first get the apple, then visit the hut, but never go to the tree on the way",
     "F (apple & F house) & G !tree"),
])  # fmt: skip
def test_negation_readings_need_the_switch(grammar, sentence, formula):
    assert grammar.interpret(sentence) == set()
    assert only_reading(grammar, sentence, negation=True)[0] == canon(formula)


@pytest.mark.parametrize("name", ["machine", "open"])
def test_negation_only_with_the_switch(name):
    grammar, rng = GRAMMARS[name], random.Random(1)
    assert not any("!" in grammar.sample(rng).formula for _ in range(500))
    assert any("!" in grammar.sample(rng, negation=True).formula for _ in range(500))
    assert "not" in grammar.lexicon(negation=True)
    if name == "machine":  # in the open grammar "not" also spells positive phrases
        assert "not" not in grammar.lexicon()


@pytest.mark.parametrize("name", ["machine", "open"])
def test_sampling_is_deterministic_per_seed(name):
    grammar = GRAMMARS[name]

    def draw(seed):
        rng = random.Random(seed)
        return [grammar.sample(rng) for _ in range(50)]

    assert draw(3) == draw(3)
    assert draw(3) != draw(4)


@pytest.mark.parametrize("name", ["machine", "open"])
def test_samples_are_consistent(name):
    """Formulas are canonical over base atoms, labels fit shapes, and parsing recovers them."""
    grammar, rng = GRAMMARS[name], random.Random(2)
    for i in range(120):
        s = grammar.sample(rng, cls=CLASSES[i % 6], negation=i % 4 == 0)
        f = parse(s.formula)
        assert s.formula == str(f) and f.atoms() <= set(BASE_ATOMS)
        assert s.cls == CLASSES[i % 6]
        assert (s.formula, s.cls) in grammar.interpret(s.sentence, negation=i % 4 == 0)
        assert s.sentence == s.sentence.lower() and " ," not in s.sentence
        plain = not any(k.startswith(("Sequence", "Until")) for k in s.derivation)
        if plain and "!" not in s.formula:
            assert syntactic_class(f) == s.cls, s


def test_open_sequencing_and_until_shapes():
    rng, seen = random.Random(5), Counter()
    for _ in range(600):
        s = OPEN_GRAMMAR.sample(rng, cls="guarantee")
        kinds = {k.split(" -> ")[0] for k in s.derivation} & {"Sequence", "Until"}
        for kind in kinds:
            seen[kind] += 1
            assert ("U" in s.formula) if kind == "Until" else (" & F " in s.formula)
    assert seen["Sequence"] > 20 and seen["Until"] > 20


def test_machine_statistics_near_the_paper():
    """1,000 commands: class counts (paper 264/204/52/243/214/23), 17.7 ± 8.4 words, 44 types."""
    rng = random.Random(0)
    samples = [MACHINE_GRAMMAR.sample(rng) for _ in range(1000)]
    counts = Counter(s.cls for s in samples)
    for cls, paper in PAPER_CLASS_COUNTS.items():
        assert abs(counts[cls] - paper) < 45, (cls, counts[cls], paper)
    words = [len([t for t in tokenize(s.sentence) if t != ","]) for s in samples]
    assert 15 < statistics.mean(words) < 20 and 6 < statistics.stdev(words) < 11
    # the paper split on spaces ("times," is a word) and counted <unk> <pad> <s> </s>: 40 + 4
    assert len({w for s in samples for w in s.sentence.split()}) + 4 == 44
    assert len(MACHINE_GRAMMAR.lexicon()) == 38  # 37 words and ","


def test_open_lexicon_and_unambiguous_objects():
    assert len([w for w in OPEN_GRAMMAR.lexicon() if w != ","]) >= 250
    meaning = {}
    for p in OPEN_GRAMMAR.productions(negation=True):
        if p.formula in BASE_ATOMS:
            assert meaning.setdefault(p.rhs, p.formula) == p.formula, p.key


def test_phrasing_keys_leave_out_lexical_choices():
    rng = random.Random(6)
    samples = [OPEN_GRAMMAR.sample(rng) for _ in range(500)]
    lexical = {
        "Det",
        "Item",
        "Landmark",
        "Apple",
        "Orange",
        "Pear",
        "Flag",
        "House",
        "Tree",
        "ItemVerb",
        "ItemVerbIng",
        "PlaceVerb",
        "PlaceVerbIng",
        "Predicate",
        "BinOp",
    }
    for s in samples:
        assert s.phrasing == OPEN_GRAMMAR.phrasing_key(s.derivation)
        assert s.phrasing[0].startswith("S -> ")
        assert not {k.split(" -> ")[0] for k in s.phrasing} & lexical
    keys = Counter(s.phrasing for s in samples)
    assert len(keys) > 100 and max(keys.values()) > 5  # many phrasings, some shared


def test_cls_and_errors():
    rng = random.Random(7)
    assert {MACHINE_GRAMMAR.sample(rng, cls="reactivity").cls for _ in range(5)} == {"reactivity"}
    with pytest.raises(ValueError):
        MACHINE_GRAMMAR.sample(rng, cls="until")
    with pytest.raises(ValueError):
        Grammar("S -> <Safety>\nSafety -> always <P> => G ({0})")  # P undefined
    with pytest.raises(ValueError):
        Grammar("S -> <A>\nA -> <A> and <A>")  # no way out of the recursion
    assert load_grammar("machine") is MACHINE_GRAMMAR
