"""One command per verb, unchanged for users: the ``python -m`` targets are shims of
:mod:`ltl_torchrl.cli` that keep their arguments, outputs and one-line errors; evaluation's
input errors (a missing checkpoint or split, which the removed ``--config-name eval`` stage
refused too) are one ``error:`` line and exit 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from ltl_torchrl.cli import data as data_cli
from ltl_torchrl.cli import eval as eval_cli

CHECKPOINT = Path(__file__).parents[2] / "checkpoints" / "parser-supervised.pt"
LINE = {"sentence": "eventually take the apple", "formula": "F apple", "demos": [
    {"map": {"agent": [3, 3], "facing": "down", "objects": {"apple": [1, 3]}},
     "actions": ["up", "use"]}]}


def python_m(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True,
                          timeout=300, **kw)


@pytest.mark.parametrize("module, words", [
    ("ltl_torchrl.data", ["generate", "stats", "check"]),
    ("ltl_torchrl.eval", ["parser", "planner", "planner-curve"]),
    ("ltl_torchrl.parse", ["JSON lines", "--execute"]),
])
def test_help_of_each_command(module, words):
    proc = python_m(module, "--help")
    assert proc.returncode == 0, proc.stderr
    assert f"usage: python -m {module}" in proc.stdout
    for word in words:
        assert word in proc.stdout


def test_data_generate_through_the_shim(tmp_path):
    """``python -m ltl_torchrl.data generate`` (the one data-generation command) writes the
    splits and prints its summary; ``check`` then accepts them."""
    proc = python_m("ltl_torchrl.data", "generate", "--out", str(tmp_path), "--num-commands",
                    "12", "--demos", "1", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f"wrote {tmp_path}/{{train,val,test}}.jsonl and stats.json")
    assert {p.name for p in tmp_path.iterdir()} >= {"train.jsonl", "val.jsonl", "test.jsonl",
                                                    "stats.json"}
    assert data_cli.main(["check", str(tmp_path / "test.jsonl"), "--require-formula"]) == 0


def test_a_bad_data_input_is_one_error_line():
    proc = python_m("ltl_torchrl.data", "stats", "/nonexistent/dir")
    assert proc.returncode == 2 and proc.stderr == "error: /nonexistent/dir: not a directory\n"


def _one_error_line(capsys, argv: list[str]) -> str:
    assert eval_cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err, err
    return err


def test_eval_parser_missing_checkpoint(tmp_path, capsys):
    split = tmp_path / "test.jsonl"
    split.write_text(json.dumps(LINE) + "\n")
    missing = tmp_path / "nope.pt"
    err = _one_error_line(capsys, ["parser", "--checkpoint", str(missing), "--split",
                                   str(split)])
    assert str(missing) in err


def test_eval_parser_missing_split(tmp_path, capsys):
    missing = tmp_path / "test.jsonl"
    err = _one_error_line(capsys, ["parser", "--checkpoint", str(CHECKPOINT), "--split",
                                   str(missing)])
    assert str(missing) in err


def test_eval_parser_through_the_shim_scores_beside_random(tmp_path):
    """What the removed eval stage wrote in its table, the one evaluation command prints: the
    parser's row and (``--random``) the Random baseline's, on the same split."""
    split = tmp_path / "test.jsonl"
    split.write_text(json.dumps(LINE) + "\n")
    rows = {}
    for flags in (["--checkpoint", str(CHECKPOINT)], ["--random"]):
        proc = python_m("ltl_torchrl.eval", "parser", *flags, "--split", str(split), "--json",
                        "--beam", "2")
        assert proc.returncode == 0, proc.stderr
        report = json.loads(proc.stdout)
        rows[report["model"]] = report["overall"]
    assert set(rows) == {"parser (beam 2)", "random"}
    assert rows["parser (beam 2)"]["exact"] == 1.0
