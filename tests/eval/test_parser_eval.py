"""``python -m ltl_torchrl.eval parser``: decoding settings out of range are one error line
(``--beam 0`` was a traceback, ``--max-len 0`` silently the model's default)."""

import json
from pathlib import Path

import pytest

from ltl_torchrl.eval.__main__ import main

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
])
def test_decoding_settings_below_one_are_refused(tmp_path, capsys, flags, words):
    split = tmp_path / "split.jsonl"
    split.write_text(json.dumps(LINE) + "\n")
    argv = ["parser", "--checkpoint", str(CHECKPOINT), "--split", str(split), *flags]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == f"error: {words}\n"
