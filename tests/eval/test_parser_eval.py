"""``python -m ltl_torchrl.eval parser``: decoding settings out of range are one error line
(``--beam 0`` was a traceback, ``--max-len 0`` silently the model's default)."""

import json
from pathlib import Path

import pytest

from ltl_torchrl.cli.eval import main

CHECKPOINT = Path(__file__).parents[2] / "checkpoints" / "parser-supervised.pt"
LINE = {"sentence": "eventually take the apple", "formula": "F apple", "demos": [
    {"map": {"agent": [3, 3], "facing": "down", "objects": {"apple": [1, 3]}},
     "actions": ["up", "use"]}]}


@pytest.mark.parametrize("flags, words", [
    (["--beam", "0"], "the beam width must be at least 1, got 0"),  # was a traceback
    (["--beam", "-2"], "the beam width must be at least 1, got -2"),
    (["--max-len", "0"], "the formula length budget (max_len) must be at least 1, got 0"),
    (["--decode", "greedy", "--max-len", "-1"],
     "the formula length budget (max_len) must be at least 1, got -1"),
    (["--decode", "mbr", "--mbr-cover", "-1"],
     "MBR needs maps >= 1 and weights >= 0, got MBR(maps=32, cover=-1.0, covered=0.0, seed=0)"),
    (["--decode", "mbr", "--mbr-maps", "0"],
     "MBR needs maps >= 1 and weights >= 0, got MBR(maps=0, cover=8.0, covered=0.0, seed=0)"),
])
def test_decoding_settings_below_one_are_refused(tmp_path, capsys, flags, words):
    split = tmp_path / "split.jsonl"
    split.write_text(json.dumps(LINE) + "\n")
    argv = ["parser", "--checkpoint", str(CHECKPOINT), "--split", str(split), *flags]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == f"error: {words}\n"


def test_rows_by_construction_and_novelty(tmp_path, capsys):
    """``--by construction`` labels sequencing, until and avoidance (else the class);
    ``--by novelty`` labels the commands whose construction, else a word, ``train.jsonl`` beside
    the split (or ``--train``) never has."""
    def line(sentence, formula):
        return json.dumps({**LINE, "sentence": sentence, "formula": formula}) + "\n"

    (tmp_path / "train.jsonl").write_text(line("eventually take the apple", "F apple"))
    split = tmp_path / "test.jsonl"
    split.write_text(line("eventually take the apple", "F apple")
                     + line("take the apple, then take the apple", "F (apple & F apple)")
                     + line("someday take the apple until the apple", "apple U apple")
                     + line("take the apple without going near the tree", "F apple & G !tree"))
    argv = ["parser", "--truth", "--split", str(split), "--by", "construction",
            "--by", "novelty", "--json"]
    assert main(argv) == 0
    report = json.loads(capsys.readouterr().out)
    assert {k: v["n"] for k, v in report["by_construction"].items()} == {
        "guarantee": 1, "sequence": 1, "until": 1, "avoid": 1}
    assert {k: v["n"] for k, v in report["by_novelty"].items()} == {
        "seen words": 1, "unseen construction": 3}  # the sequence, the until, the avoidance
    (tmp_path / "own.jsonl").write_text(line("eventually take the apple", "F apple")
                                        + line("take the apple, then take the apple",
                                               "F (apple & F apple)"))
    assert main([*argv, "--train", str(tmp_path / "own.jsonl")]) == 0
    report = json.loads(capsys.readouterr().out)
    assert {k: v["n"] for k, v in report["by_novelty"].items()} == {
        "seen words": 2, "unseen construction": 2}
    (tmp_path / "train.jsonl").unlink()
    assert main(argv) == 2
    assert "train.jsonl (the training split beside" in capsys.readouterr().err
    assert main([*argv, "--train", str(tmp_path / "nope.jsonl")]) == 2
    assert capsys.readouterr().err.endswith("nope.jsonl (--train) does not exist\n")
