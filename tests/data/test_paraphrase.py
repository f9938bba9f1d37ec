"""``data.paraphrase.grammar_pairs``: more supervised pairs that leave the held-out splits
held out."""

import dataclasses
import random
from collections import Counter

import pytest

from ltl_torchrl.data import generate
from ltl_torchrl.data.grammar import load_grammar, tokenize
from ltl_torchrl.data.grammars.everyday import HELD_OUT
from ltl_torchrl.data.heldout_words import kept_words
from ltl_torchrl.data.paraphrase import grammar_pairs, held_phrasings
from ltl_torchrl.ltl import canonical, parse


def test_pairs_avoid_the_held_out_formulas_and_the_training_sentences():
    first = grammar_pairs("machine", 200, seed=1)
    exclude = {c.formula for c in first[:100]}
    seen = {c.sentence for c in first[100:]}
    pairs = grammar_pairs("machine", 300, seed=1, exclude=exclude, seen=seen, max_size=9)
    assert len(pairs) == 300 and len({c.sentence for c in pairs}) == 300
    assert not {canonical(parse(f)) for f in exclude} & {canonical(c.parsed) for c in pairs}
    assert not seen & {c.sentence for c in pairs}
    assert all(parse(c.formula).size <= 9 and not c.demos and c.cls for c in pairs)
    assert [c.sentence for c in grammar_pairs("machine", 20, seed=1)] == [
        c.sentence for c in first[:20]]  # seeded


def test_everyday_pairs_never_say_a_test_only_word():
    held = set(kept_words(HELD_OUT))
    pairs = grammar_pairs("everyday", 500, seed=0)
    assert not any(held & set(tokenize(c.sentence)) for c in pairs)
    assert any("then" in tokenize(c.sentence) for c in pairs)  # its constructions are there


def test_a_grammar_that_runs_out_of_new_pairs_says_so():
    every = {c.formula for c in grammar_pairs("machine", 300, seed=0)}
    with pytest.raises(ValueError, match="new pairs"):
        grammar_pairs("machine", 5, seed=0, exclude=every, max_size=1)


def test_held_out_phrasings_are_recovered_and_kept_out(tmp_path):
    """The open variant holds test phrasings out of training: their keys, not saved, come back
    by generating the dataset again from its stats; a pair never has one, and a dataset that
    does not match its stats is refused."""
    ds = generate(num_commands=30, demos=1, variant="open", seed=3)
    test = ds.splits["test"]
    assert held_phrasings(ds.stats, test) == {ds.phrasings[c.id] for c in test}
    assert held_phrasings(generate(num_commands=20, demos=1, seed=0).stats, []) == set()
    grammar, rng = load_grammar("open"), random.Random(0)  # grammar_pairs' own stream
    samples = [grammar.sample(rng) for _ in range(200)]
    common = Counter(s.phrasing for s in samples).most_common(1)[0][0]
    said = {s.sentence for s in samples if s.phrasing == common}
    assert said & {c.sentence for c in grammar_pairs("open", 100, seed=0)}
    assert not said & {c.sentence for c in grammar_pairs("open", 100, seed=0, phrasings={common})}
    wrong = [dataclasses.replace(test[0], sentence="go to the tree")]
    with pytest.raises(ValueError, match="cannot be recovered"):
        held_phrasings(ds.stats, wrong)
