"""Minimum-Bayes-risk decoding by execution: the acceptance matrix on sampled worlds, the
choice it makes, and what it does to a weakly supervised parser's Exec."""

import pytest
import torch

from ltl_torchrl.data import generate
from ltl_torchrl.eval.metrics import executes
from ltl_torchrl.ltl import parse
from ltl_torchrl.models import load_parser
from ltl_torchrl.models.mbr import MBR, acceptance, mbr_first
from ltl_torchrl.train.common import REPO_ROOT


def test_acceptance_counts_which_formula_accepts_whose_demonstrations():
    both, tree = parse("F tree & F apple"), parse("F tree")
    acc = acceptance([both, tree], 16, torch.Generator().manual_seed(0))
    assert acc.shape == (2, 2) and acc[0, 0] == acc[1, 1] == 1
    assert acc[1, 0] == 1  # every demonstration of both visits the tree
    assert acc[0, 1] < 0.5  # a walk to the tree rarely takes the apple on the way


def test_mbr_moves_the_reading_that_covers_the_others_to_the_front():
    both, tree = parse("F tree & F apple"), parse("F tree")
    candidates = [(both, -0.5), (tree, -0.6), (parse("G pear"), -9.0)]
    out = mbr_first("go to the tree", candidates, pool=2)
    assert out[0][0] == tree and sorted(map(str, (f for f, _ in out))) == sorted(
        str(f) for f, _ in candidates)
    assert out == mbr_first("go to the tree", candidates, pool=2)  # seeded by the sentence
    assert mbr_first("go to the tree", candidates, pool=2, mbr=MBR(cover=0, covered=8))[0][0] \
        == both  # weighing Plan's question alone keeps the tighter reading
    assert mbr_first("x", candidates, pool=1) == candidates  # nothing to choose from
    with pytest.raises(ValueError, match="MBR needs"):
        MBR(maps=0)


def test_mbr_decoding_raises_the_weak_parsers_exec():
    commands = [c for split in generate(num_commands=100, demos=3, seed=11).splits.values()
                for c in split]
    parser = load_parser(REPO_ROOT / "checkpoints" / "parser-weak.pt")
    sentences = [c.sentence for c in commands]
    execs = {}
    for mode in ("beam", "mbr"):
        preds = parser.parse(sentences, mode=mode)
        execs[mode] = sum(executes(p, [d.trace for d in c.demos])
                          for p, c in zip(preds, commands, strict=True)) / len(commands)
    assert execs["mbr"] >= execs["beam"] + 0.02, execs


def test_mbr_without_weights_is_the_beam_and_a_larger_cover_accepts_no_fewer_demos():
    commands = [c for split in generate(num_commands=30, demos=3, seed=12).splits.values()
                for c in split]
    parser = load_parser(REPO_ROOT / "checkpoints" / "parser-weak.pt")
    sentences = [c.sentence for c in commands]
    beam = parser.parse(sentences, mode="beam")
    assert parser.parse(sentences, mode="mbr", mbr=MBR(cover=0)) == beam
    execs = {}
    for cover in (8, 32):
        preds = parser.parse(sentences, mode="mbr", mbr=MBR(cover=cover))
        execs[cover] = sum(executes(p, [d.trace for d in c.demos])
                           for p, c in zip(preds, commands, strict=True))
    assert execs[32] >= execs[8], execs
