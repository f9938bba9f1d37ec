"""The top-level library: released checkpoints by name from anywhere, parse results (simplified
best, n-best, unknown words, inexpressible negation), executions and their frames."""

from __future__ import annotations

import doctest
import importlib
import shutil

import numpy as np
import pytest
from PIL import Image

from ltl_torchrl import Parser, ParseResult, Planner, random_map
from ltl_torchrl.api import CHECKPOINTS_ENV, SOURCE_ROOT, find_checkpoint, negation_words
from ltl_torchrl.envs import Map
from ltl_torchrl.ltl import parse
from ltl_torchrl.models import Parser as ParserModel
from ltl_torchrl.models import ParserConfig, WordVocab
from ltl_torchrl.train.checkpoint import CheckpointError


@pytest.mark.parametrize("name", ["ltl_torchrl.api", "ltl_torchrl.envs.render"])
def test_docstring_examples(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0 and result.attempted > 0


@pytest.fixture(scope="module")
def parser() -> Parser:
    return Parser.load("supervised")


def test_released_names_resolve_from_any_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    released = SOURCE_ROOT / "checkpoints"
    assert find_checkpoint("supervised", "parser") == released / "parser-supervised.pt"
    assert find_checkpoint("wide", "planner") == released / "planner-wide.pt"
    assert find_checkpoint("checkpoints/planner.pt", "planner") == released / "planner.pt"
    own = tmp_path / "mine"
    own.mkdir()
    shutil.copy(released / "planner-narrow.pt", own / "planner.pt")
    monkeypatch.setenv(CHECKPOINTS_ENV, str(own))  # searched first
    assert find_checkpoint("planner", "planner") == own / "planner.pt"
    assert find_checkpoint("supervised", "parser") == released / "parser-supervised.pt"
    with pytest.raises(CheckpointError, match=r"no released parser checkpoint 'nope'.*supervised"):
        find_checkpoint("nope", "parser")
    with pytest.raises(CheckpointError, match="does not exist"):
        find_checkpoint("runs/missing.pt", "parser")
    with pytest.raises(CheckpointError, match="'seq2seq' checkpoint, expected 'parser'"):
        Parser.load("seq2seq")


def test_a_string_gives_a_result_a_list_gives_a_list(parser):
    r = parser.parse("eventually take the apple")
    assert isinstance(r, ParseResult) and str(r) == str(r.formula) == "F apple"
    assert not r.guess and not r.unknown_words and not r.notes
    assert [x.formula for x in parser.parse(["eventually take the apple", "go to the tree"])] == [
        r.formula, parser.parse("go to the tree").formula]
    assert parser.parse([]) == []


def test_the_best_formula_is_simplified_and_decoded_is_what_eval_scores(parser):
    sentence = "eventually go to the flag or eventually go to the flag"
    r = parser.parse(sentence)
    assert r.decoded is parser.model.parse([sentence])[0]  # the model's own beam search
    assert str(r.decoded) == "F flag | F flag" and str(r.formula) == "F flag"
    formulas = [f for f, _ in r.nbest]
    scores = [s for _, s in r.nbest]
    assert formulas[0] is r.formula and len(set(formulas)) == len(formulas)
    assert scores == sorted(scores, reverse=True) and len(formulas) <= parser.beam


def test_greedy_has_one_candidate(parser):
    greedy = Parser(parser.model, decode="greedy")
    r = greedy.parse("eventually take the apple")
    assert len(r.nbest) == 1 and r.nbest[0][0] is r.formula and r.nbest[0][1] <= 0
    with pytest.raises(ValueError, match="beam width"):
        Parser(parser.model, beam=0)


def test_mbr_puts_its_choice_first_among_the_beams_candidates():
    weak = Parser.load("weak")
    mbr = Parser(weak.model, decode="mbr")
    sentence = "always be around the house or at all times, be near the flag and possess the orange"
    r, beam = mbr.parse(sentence), weak.parse(sentence)
    assert r.decoded == weak.model.parse([sentence], mode="mbr")[0]
    assert {f for f, _ in r.nbest} == {f for f, _ in beam.nbest}  # the same beam, reordered


def test_unknown_words_make_a_guess(parser):
    r = parser.parse("eventually take the zqxv and the vvkpq")
    assert r.unknown_words == ("zqxv", "vvkpq") and r.guess
    assert "zqxv, vvkpq" in r.notes[0] and "guess" in r.notes[0]
    assert parser.parse("blorfzq zargqx").notes[0].startswith("none of the words")
    assert parser.parse("").guess and parser.parse("!!!").notes[0].startswith("no words")
    row = r.to_json()
    assert row["unknown_words"] == ["zqxv", "vvkpq"] and row["guess"] and "guess" in row["note"]


def test_words_never_seen_in_training_are_read_by_their_pretrained_meaning(parser):
    r = parser.parse("eventually take the banana and go to the dwelling")
    assert r.unseen_words == ("banana", "dwelling") and not r.unknown_words and not r.guess
    assert "pretrained meaning: banana, dwelling" in r.notes[0]
    assert r.to_json()["unseen_words"] == ["banana", "dwelling"]


def test_negation_the_parser_cannot_express_is_reported(parser):
    assert not parser.negation
    for sentence in ("do not go to the flag", "never take the apple", "always avoid the tree",
                     "don't go to the house", "take the pear without touching the tree"):
        r = parser.parse(sentence)
        assert r.negation_unsupported and "cannot express negation" in r.notes[-1]
    assert not parser.parse("eventually take the apple").negation_unsupported
    assert negation_words("never stop going to the flag, do not ever stop") == []
    assert negation_words("hold the pear without a break, and without interruption") == []
    assert negation_words("get the apple without going to the house") == ["without"]
    assert negation_words("get the apple without a visit to the house") == ["without"]
    with_not = Parser(ParserModel(WordVocab.build(["do not go to the flag"]),
                                  ParserConfig(glove=False, negation=True, max_len=5)))
    assert with_not.negation and not with_not.parse("do not go to the flag").negation_unsupported


def test_the_avoidance_release_says_never_and_its_planner_keeps_away():
    """``supervised-everyday-negation`` reads the first sentences a new user tries into the
    formulas they mean (``then``, ``avoid``, ``without``); the everyday planner executes the
    avoidance without ever meeting what it avoids, on more maps than ``planner.pt``, which
    never learnt ``!``."""
    parser = Parser.load("supervised-everyday-negation")
    assert parser.negation
    said = {"go to the tree and then get the apple": "F (tree & F apple)",
            "always avoid the house": "G !house",
            "get the apple without going near the house": "F apple & G !house"}
    for sentence, formula in said.items():
        r = parser.parse(sentence)
        assert str(r.formula) == formula and not r.negation_unsupported, sentence
    everyday, released = Planner.load("everyday"), Planner.load()
    maps = [random_map("F apple & G !house", seed=s) for s in range(12)]
    runs = [everyday.execute(r, m) for m in maps]
    assert all("house" not in step for run in runs for step in run.trace)
    assert sum(run.success for run in runs) > sum(released.execute(r, m).success for m in maps)


MAP = Map(agent=(3, 3), facing="down", objects={"apple": (1, 3), "tree": (6, 6)})


def test_execution_has_actions_trace_verdict_and_frames(tmp_path):
    run = Planner.load().execute("F apple", MAP)
    assert run.success and run.steps == len(run.actions) > 0
    assert set(run.actions) <= {"down", "up", "left", "right", "use"}
    assert len(run.trace) == run.steps + 1 and "apple" in run.trace[-1]
    assert len(run.frames) == run.steps + 1
    assert {f.shape for f in run.frames} == {run.frames[0].shape}
    assert run.frames[0].dtype == np.uint8 and run.frames[0].shape[2] == 3
    run.save_gif(tmp_path / "run.gif")
    with Image.open(tmp_path / "run.gif") as gif:
        assert gif.n_frames == len(run.frames)
        assert (np.asarray(gif.convert("RGB")) == run.frames[0]).all()
    failed = Planner.load().execute(parse("F apple"), MAP.to_json(), horizon=1)
    assert not failed.success and failed.steps == 1


def test_random_maps_are_seeded_hold_the_objects_and_can_be_satisfied():
    a, b = random_map("F pear & F house", seed=5), random_map("F pear & F house", seed=5)
    assert a == b and {"pear", "house"} <= set(a.objects)
    assert random_map("F pear & F house", seed=6) != a
    with pytest.raises(ValueError, match=r"none of 4 maps lets F apple & G !apple be"):
        random_map("F apple & G !apple", draws=4)
