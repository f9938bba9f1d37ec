"""The word-alignment lexicon: IBM Model 1 over formula parts, as its formula says; EM that
never lowers the likelihood; ties broken by words the commands share."""

import math
import random

import pytest
import torch

from ltl_torchrl.ltl import parse
from ltl_torchrl.models.lexicon import NULL, Lexicon, parts


def reference_log_prob(lex: Lexicon, words, formula) -> float:
    """``sum_w log(1 / (|parts| + 1) * sum_e t(w | e))``, one pair at a time."""
    ps = [NULL, *parts(formula)]
    total = 0.0
    for w in words:
        if w not in lex.word_index:
            continue
        j = lex.word_index[w]
        s = sum(float(lex.t[lex.part_index[e], j]) if e in lex.part_index else 0.0 for e in ps)
        total += math.log(max(s / len(ps), lex.floor))
    return total


def marginal_log_likelihood(lex: Lexicon, words, candidates) -> float:
    """``sum_i log mean_{z in candidates_i} p(x_i | z)``."""
    out = 0.0
    for x, c in zip(words, candidates, strict=True):
        lp = lex.log_prob([x] * len(c), c)
        out += float(torch.logsumexp(lp.double(), 0)) - math.log(len(c))
    return out


OBJECTS = ("apple", "orange", "pear", "flag", "house", "tree")
VERBS = ("go to the", "take the", "hold the", "be near the")
SAYS = {"F": "eventually {}", "G": "always {}", "G F": "{} repeatedly"}


def toy_commands(decided: int = 80, tied: int = 20, seed: int = 0):
    """Two-clause commands whose formula is decided (say their demonstrations accept only
    ``op a & op' b``) and one-clause ones whose candidates are ``F p, G p, G F p, F G p``
    (tied by the demonstrations); the truth of each tied one, and the words of all."""
    rng = random.Random(seed)
    words, cands, truth = [], [], []
    for i in range(decided + tied):
        ops = [rng.choice(list(SAYS)) for _ in range(1 if i >= decided else 2)]
        objs = rng.sample(OBJECTS, len(ops))
        said = [SAYS[op].format(f"{rng.choice(VERBS)} {o}")
                for op, o in zip(ops, objs, strict=True)]
        words.append(" and ".join(said).split())
        formula = parse(" & ".join(f"{op} {o}" for op, o in zip(ops, objs, strict=True)))
        if i < decided:
            cands.append([formula])
        else:
            cands.append([parse(f"{op} {objs[0]}") for op in ("F", "G", "G F", "F G")])
            truth.append(formula)
    return words, cands, truth


@pytest.fixture()
def toy():
    words, cands, _ = toy_commands(decided=8, tied=6)
    return words, cands


def test_before_fitting_every_formula_is_equally_probable():
    lex = Lexicon()
    lp = lex.log_prob([["go", "to", "the", "tree"]] * 3,
                      [parse("tree"), parse("G F tree"), parse("F tree & G (tree | flag)")])
    assert torch.equal(lp, torch.zeros(3))


def test_batched_log_prob_equals_the_formula(toy):
    words, cands = toy
    lex = Lexicon(iterations=3)
    lex.fit(words, cands)
    pairs = [(x, f) for x, c in zip(words, cands, strict=True) for f in c]
    pairs += [(["always", "walk", "the", "flag"], parse("G (flag | tree)")),  # unseen part, word
              (["keep", "doing", "it"], parse("F G house"))]
    lp = lex.log_prob([x for x, _ in pairs], [f for _, f in pairs])
    assert lp.tolist() == pytest.approx([reference_log_prob(lex, x, f) for x, f in pairs],
                                        rel=1e-5)


def test_em_never_lowers_the_marginal_likelihood(toy):
    words, cands = toy
    ll = []
    for iterations in range(6):
        lex = Lexicon(iterations=iterations)
        lex.fit(words, cands)
        ll.append(marginal_log_likelihood(lex, words, cands))
    assert all(b >= a - 1e-6 for a, b in zip(ll, ll[1:], strict=False)), ll
    assert ll[-1] > ll[0] + 1.0, ll


def test_shared_words_break_the_demonstrations_ties():
    words, cands, truth = toy_commands()
    tied = slice(len(words) - len(truth), None)
    lex = Lexicon()
    lex.fit(words, cands)
    right = sum(a == b for a, b in zip(lex.best(words, cands)[tied], truth, strict=True))
    assert right >= 0.75 * len(truth), right  # 16-19 of 20 over generator seeds 0-5
    unfitted = Lexicon().best(words, cands)[tied]  # nothing to go by: the first candidate
    assert sum(a == b for a, b in zip(unfitted, truth, strict=True)) <= 0.5 * len(truth)


def test_a_fit_depends_on_its_data_alone(toy):
    words, cands = toy
    a, b = Lexicon(), Lexicon()
    b.fit(words[:2], cands[:2])
    for lex in (a, b):
        lex.fit(words, cands)
    assert torch.equal(a.t, b.t) and a.part_index == b.part_index
