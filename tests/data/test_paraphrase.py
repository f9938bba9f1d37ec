"""``data.paraphrase.grammar_pairs``: more supervised pairs that leave the held-out splits
held out."""

import pytest

from ltl_torchrl.data.grammar import tokenize
from ltl_torchrl.data.grammars.everyday import HELD_OUT
from ltl_torchrl.data.heldout_words import kept_words
from ltl_torchrl.data.paraphrase import grammar_pairs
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
