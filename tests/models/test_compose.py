"""Clause composition: a command cut at its connectives, each part read by the parser, the
readings joined — the truth of a command with several clauses among the joins."""

import re

from ltl_torchrl.data import generate
from ltl_torchrl.ltl import equivalent, parse
from ltl_torchrl.models import load_parser
from ltl_torchrl.models.compose import clause_cuts, composed, joins
from ltl_torchrl.train.common import REPO_ROOT


def test_cuts_drop_the_connective_and_keep_every_part_non_empty():
    words = "a and b or c".split()
    assert clause_cuts(words, ["and", "or"]) == [("a", "b or c"), ("a and b", "c"),
                                                 ("a", "b", "c")]
    assert clause_cuts(words, ["and", "or"], max_parts=2) == [("a", "b or c"), ("a and b", "c")]
    assert clause_cuts("and a".split(), ["and"]) == []  # no empty part
    assert clause_cuts("go to the tree".split(), ["and"]) == []


def test_joins_nest_to_the_left_with_every_operator():
    a, b, c = parse("F apple"), parse("G tree"), parse("flag")
    found = [str(f) for f in joins([[a], [b, c]], ["&", "|"])]
    assert found == [str(parse(x)) for x in ("F apple & G tree", "F apple | G tree",
                                             "F apple & flag", "F apple | flag")]
    assert next(joins([[a], [b], [c]], ["|"])) == parse("(F apple | G tree) | flag")


def test_the_parts_readings_compose_the_truth_of_multi_clause_commands():
    commands = [c for c in generate(num_commands=120, demos=1, seed=5).splits["train"]
                if len(re.findall(r"\b(and|or)\b", c.sentence)) >= 2][:20]
    parser = load_parser(REPO_ROOT / "checkpoints" / "parser-supervised.pt")
    found = composed(parser, [c.sentence for c in commands], ["and", "or"], width=1,
                     max_size=20)
    assert len(commands) == 20 and all(len(set(f)) == len(f) for f in found)
    assert all(f.size <= 20 for fs in found for f in fs)
    hits = sum(any(equivalent(f, c.parsed) for f in fs)
               for c, fs in zip(commands, found, strict=True))
    assert hits >= 14  # most of them: the clauses are commands the parser reads
    assert composed(parser, [c.sentence for c in commands], ["xyz"]) == [[]] * 20


def test_recombine_joins_two_pairs_left_to_right_and_respects_its_bounds():
    import torch

    from ltl_torchrl.models.compose import recombine
    pairs = [("eventually go to the tree", parse("F tree")),
             ("always hold the pear", parse("G pear")),
             ("eventually take the apple or go to the flag", parse("F apple | F flag"))]
    out = recombine(pairs, 12, torch.Generator().manual_seed(0))
    assert len(out) == len({s for s, _ in out}) >= 8  # distinct
    said = {f: s for s, f in pairs}
    for sentence, formula in out:
        assert formula.op in ("&", "|")
        head, tail = formula.children
        assert tail.op not in ("&", "|")  # the tail is never a join: it reads left to right
        word = {"&": "and", "|": "or"}[formula.op]
        assert sentence == f"{said[head]} {word} {said[tail]}"
    again = recombine(pairs, 12, torch.Generator().manual_seed(0))
    assert again == out  # seeded
    avoid = {s for s, _ in out[:3]}
    assert not avoid & {s for s, _ in recombine(pairs, 12, torch.Generator().manual_seed(0),
                                                avoid=avoid)}
    short = recombine(pairs, 12, torch.Generator().manual_seed(0), max_words=10, max_size=5)
    assert short and all(len(s.split()) <= 10 and f.size <= 5 for s, f in short)
    assert recombine(pairs[2:], 4, torch.Generator()) == []  # one pair: nothing to join

