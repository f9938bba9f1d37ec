"""Post-order vocabulary and the decoding mask: every masked walk is a formula within budget,
and every token outside the mask is a dead end."""

from __future__ import annotations

import random
from functools import cache

import numpy as np
import pytest
from hypothesis import given, settings
from ltl_strategies import formulas

from ltl_torchrl.ltl import (
    BASE_ATOMS,
    BOS,
    EOS,
    FULL,
    PAD,
    PAPER,
    Formalism,
    LTLSyntaxError,
    Vocabulary,
    from_rpn,
    parse,
)


def test_layout_is_fixed():
    v = Vocabulary()
    assert (PAD, BOS, EOS) == (0, 1, 2) == (v.PAD, v.BOS, v.EOS)
    assert v.tokens == ("<pad>", "<bos>", "<eos>") + BASE_ATOMS + ("G", "F", "U", "&", "|")
    full = Vocabulary(formalism=FULL)
    assert full.tokens[-7:] == ("G", "F", "X", "!", "U", "&", "|") and len(full) == 16
    assert list(v.depth_delta) == [0, 0, 0] + [1] * 6 + [0, 0, -1, -1, -1]


@settings(max_examples=200, deadline=None)
@given(formulas(atoms=BASE_ATOMS, formalism=PAPER, max_leaves=8))
def test_encode_decode_round_trip(f):
    v = Vocabulary()
    ids = v.encode(f)
    assert ids[-1] == EOS and len(ids) == f.size + 1
    assert v.decode(ids) is f
    assert v.decode([BOS] + ids + [PAD, PAD]) is f
    assert v.prefix_depth(ids[:-1]) == 1


def test_encode_rejects_tokens_outside_the_vocabulary():
    v = Vocabulary()
    with pytest.raises(ValueError, match="'!'"):
        v.encode(parse("F !apple"))
    with pytest.raises(ValueError, match="closer_apple"):
        v.encode(parse("F closer_apple"))
    neg = Vocabulary(formalism=Formalism(negation=True))
    assert neg.encode(parse("F !apple"), eos=False) == [3, neg.index["!"], neg.index["F"]] \
        == [3, 11, 10]


def test_decode_errors():
    v = Vocabulary()
    with pytest.raises(LTLSyntaxError):
        v.decode([v.index["apple"], v.index["tree"], EOS])
    with pytest.raises(LTLSyntaxError):
        v.decode([v.index["&"], EOS])
    with pytest.raises(LTLSyntaxError):
        v.decode([EOS])


def test_encode_batch_pads():
    v = Vocabulary()
    out = v.encode_batch([parse("F apple"), parse("G (apple | tree)")])
    assert out.shape == (2, 5) and out.dtype == np.int64
    assert list(out[0]) == [v.index["apple"], v.index["F"], EOS, PAD, PAD]


@cache
def _completable(d: int, r: int, max_depth: int) -> bool:
    """Independent oracle: can a stack of depth d become one formula with <= r more tokens?"""
    if d == 1:
        return True
    if r <= 0:
        return False
    moves = []
    if d + 1 <= max_depth:
        moves.append(d + 1)
    if d >= 2:
        moves.append(d - 1)
    return any(_completable(e, r - 1, max_depth) for e in moves)


@pytest.mark.parametrize("formalism", [PAPER, FULL])
@pytest.mark.parametrize("max_depth", [None, 3])
def test_mask_is_exact(formalism, max_depth):
    v = Vocabulary(formalism=formalism)
    L = 14
    table = v.mask_table(L, max_depth)
    cap = max_depth or L
    assert table.shape == ((L + 1) // 2 + 1 if max_depth is None else max_depth + 1, L + 1, len(v))
    for d in range(table.shape[0]):
        for r in range(L + 1):
            row = table[d, r]
            assert np.array_equal(row, v.valid_next(d, r, max_depth))
            for tok in range(len(v)):
                kind = v.kind[tok]
                if kind == 0:
                    expected = tok == EOS and d == 1
                else:
                    arity = {1: 0, 2: 1, 3: 2}[kind]
                    e = d + int(v.depth_delta[tok])
                    expected = d >= arity and r >= 1 and e <= cap and _completable(e, r - 1, cap)
                assert row[tok] == expected, (d, r, v.tokens[tok])


@pytest.mark.parametrize("formalism", [PAPER, FULL])
def test_masked_random_walks_are_formulas_within_budget(formalism):
    v = Vocabulary(formalism=formalism)
    rng = random.Random(0)
    table = v.mask_table(20)
    for _ in range(2000):
        budget = rng.randint(1, 20)
        ids, depth = [], 0
        while True:
            allowed = np.flatnonzero(table[depth, budget - len(ids)])
            assert allowed.size > 0  # never stuck
            tok = int(rng.choice(allowed))
            if tok == EOS:
                break
            ids.append(tok)
            depth += int(v.depth_delta[tok])
        assert len(ids) <= budget
        f = from_rpn([v.tokens[i] for i in ids], atoms=v.atoms)
        assert v.decode(ids + [EOS]) is f and f.size == len(ids)


def test_max_depth_bounds_the_stack():
    v = Vocabulary()
    rng = random.Random(1)
    for _ in range(300):
        ids, depth, top = [], 0, 0
        while True:
            allowed = np.flatnonzero(v.valid_next(depth, 15 - len(ids), max_depth=2))
            tok = int(rng.choice(allowed))
            if tok == EOS:
                break
            ids.append(tok)
            depth += int(v.depth_delta[tok])
            top = max(top, depth)
        assert top <= 2


def test_batch_mask_matches_table():
    v = Vocabulary(formalism=FULL)
    table = v.mask_table(12)
    d = np.array([0, 1, 2, 3, 1, 2])
    r = np.array([12, 0, 1, 2, 5, 12])
    assert np.array_equal(v.valid_next_batch(d, r), table[d, r])
    assert not v.valid_next(0, 0).any()  # no budget, nothing to emit
    assert list(np.flatnonzero(v.valid_next(1, 0))) == [EOS]


def test_valid_next_accepts_a_prefix():
    v = Vocabulary()
    prefix = [BOS, v.index["apple"], v.index["tree"]]
    assert np.array_equal(v.valid_next(prefix, 3), v.valid_next(2, 3))
    assert v.valid_next(prefix, 1)[v.index["&"]] and not v.valid_next(prefix, 1)[v.index["G"]]
