"""The everyday variant: sequencing and until made common, and words that only test says."""

import random

import pytest

from ltl_torchrl.data import generate
from ltl_torchrl.data.grammar import OPEN_GRAMMAR, load_grammar, tokenize
from ltl_torchrl.data.grammars.everyday import HELD_OUT
from ltl_torchrl.data.heldout_words import kept_words, scrub, substitute
from ltl_torchrl.ltl import construction as ltl_construction
from ltl_torchrl.ltl import parse
from ltl_torchrl.models.glove import load_glove


def construction(formula: str) -> str:
    """``until`` / ``sequence`` when a part of the formula has that shape, else ``other``."""
    kinds = {ltl_construction(f) for f in parse(formula).subformulas()}
    return next((k for k in ("until", "sequence") if k in kinds), "other")


@pytest.mark.parametrize("name", ["open", "everyday"])
def test_the_weights_make_sequencing_and_until_common(name):
    grammar = load_grammar(name)
    rng = random.Random(0)
    kinds = [construction(grammar.sample(rng, cls="guarantee").formula) for _ in range(600)]
    share = (kinds.count("sequence") + kinds.count("until")) / len(kinds)
    assert share > 0.35 if name == "everyday" else share < 0.2


def test_uniform_choices_keep_their_random_stream():
    """The open grammar (no weights) draws what it drew before weights existed, so the
    committed data/open regenerates byte for byte."""
    assert all(OPEN_GRAMMAR.weight(p) == 1.0 for p in OPEN_GRAMMAR.productions())
    rng = random.Random(3)
    assert [OPEN_GRAMMAR.sample(rng).sentence for _ in range(2)] == [
        "keep either lingering near the tall tree or retrieving this tangerine, and also you "
        "should always stay close to that little house",
        "sooner or later start both laying your hands on the red fruit and having that "
        "clementine and carry on for good",
    ]


def test_every_held_out_word_is_a_glove_word_with_one_kept_word():
    back = kept_words(HELD_OUT)
    glove = load_glove().index
    assert set(back) <= set(glove) and set(HELD_OUT) <= set(OPEN_GRAMMAR.lexicon())
    with pytest.raises(ValueError, match="kept as"):
        kept_words({"a": ("x",), "b": ("x",)})


def test_substitute_and_scrub_rewrite_words_only_keeping_commas():
    rng = random.Random(1)
    new, used = substitute("eventually, grasp the red apple", HELD_OUT, rng)
    assert new.startswith(("someday,", "sometime,")) and new.endswith("apple")
    assert used and all(w in kept_words(HELD_OUT) for w in used)
    assert scrub(new, HELD_OUT) == "eventually, grasp the red apple"


def test_everyday_dataset_holds_its_words_out_of_training():
    ds = generate(num_commands=60, demos=1, variant="everyday", seed=0)
    report = ds.stats["held_out_words"]
    held = set(report["words"])
    for name in ("train", "val"):
        assert not any(held & set(tokenize(c.sentence)) for c in ds.splits[name])
    said = sum(1 for c in ds.splits["test"] if held & set(tokenize(c.sentence)))
    assert said == report["test_sentences_saying_one"] > 0
    assert report["train_sentences_saying_one"] == report["val_sentences_saying_one"] == 0


def test_the_oracle_demonstrates_every_sequencing_and_until_production():
    """Each template of ``Sequence`` and ``Until`` realises its formula shape, and the oracle
    finds a demonstration that the grounded formula accepts (``generate`` checks it)."""
    grammar = load_grammar("everyday")
    productions = [p for p in grammar.productions() if p.lhs in ("Sequence", "Until")]
    assert len(productions) == 20  # 13 sequencing templates, 7 until
    rng = random.Random(2)
    seen: dict[str, str] = {}
    for _ in range(3000):
        sample = grammar.sample(rng, cls="guarantee")
        for key in sample.derivation:
            if key.split(" -> ")[0] in ("Sequence", "Until"):
                seen.setdefault(key, sample.formula)
    assert len(seen) == len(productions)
    for key, formula in seen.items():
        assert construction(formula) == ("until" if key.startswith("Until") else "sequence")
    ds = generate(num_commands=60, demos=1, variant="everyday", seed=0)
    shapes = [construction(c.formula) for s in ds.splits.values() for c in s]
    assert shapes.count("sequence") >= 3 and shapes.count("until") >= 1


def test_everyday_avoidance_is_common_with_the_switch_and_absent_without():
    """With negation the everyday grammar says "never X" / "Y without X-ing" (``G ! X``) in about
    one command in ten, each formula a ``G !`` of what the words name; without it, never."""
    grammar, rng = load_grammar("everyday"), random.Random(0)
    drawn = [grammar.sample(rng, negation=True) for _ in range(600)]
    avoiding = [s for s in drawn if "!" in s.formula]
    assert 0.1 < len(avoiding) / len(drawn) < 0.5
    assert all(ltl_construction(f) == "avoid" for s in avoiding
               for f in parse(s.formula).subformulas() if f.op == "G" and f.children[0].op == "!")
    assert not any("you you" in s.sentence for s in drawn)
    assert not any("!" in grammar.sample(rng).formula for _ in range(300))


def test_everyday_negation_dataset_demonstrates_its_avoidance():
    """Every avoidance command of a small everyday dataset with the switch has demonstrations
    whose stored traces satisfy its grounded formula and never hold what it avoids."""
    from ltl_torchrl.ltl import accepts, ground

    ds = generate(num_commands=40, demos=1, variant="everyday", seed=0, negation=True)
    avoiding = [c for split in ds.splits.values() for c in split if "!" in c.formula]
    assert len(avoiding) >= 3
    for c in avoiding:
        never = [g.children[0].children[0] for g in c.parsed.subformulas()
                 if g.op == "G" and g.children[0].op == "!"]
        for d in c.demos:
            sets = [set(s) for s in d.trace]
            assert accepts(ground(c.parsed), sets)
            if c.parsed.op == "&":  # a conjunct: the trace meets none of what is avoided
                assert not any(accepts(n, [s]) for n in never for s in sets)
