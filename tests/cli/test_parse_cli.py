"""``python -m ltl_torchrl.parse`` (:mod:`ltl_torchrl.cli.parse`): fast help, one-line errors,
JSON lines that stay UTF-8, and one command from a sentence to an executed GIF."""

from __future__ import annotations

import io
import json
import subprocess
import sys

import pytest
from PIL import Image

from ltl_torchrl.cli.parse import INVALID_UTF8, main
from ltl_torchrl.envs import Map


def test_help_explains_the_modes_and_imports_no_torch():
    code = ("import sys\nfrom ltl_torchrl.parse import main\n"  # the -m shim
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            "print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=60).stdout
    assert out.rstrip().endswith("False")
    for text in ("JSON lines", "U+FFFD", "--execute", "--gif", "released name", "error:"):
        assert text in out


@pytest.mark.parametrize("argv, message", [
    (["--beam", "0", "x"], "error: --beam must be >= 1, got 0"),
    (["--beam", "x"], "error: argument --beam: invalid int value: 'x'"),
    (["--execute"], "error: --execute needs a sentence"),
    (["--checkpoint", "nope", "x"], "error: no released parser checkpoint 'nope'"),
])
def test_errors_are_one_line_and_exit_2(argv, message, capsys):
    try:
        rc = main(argv)
    except SystemExit as stop:  # argparse's own errors
        rc = stop.code
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and err.startswith(message)


def test_sentence_prints_simplified_formula_and_nbest(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # the released checkpoint is found from anywhere
    assert main(["eventually", "go", "to", "the", "flag", "or", "eventually", "go", "to", "the",
                 "flag"]) == 0
    formula, pretty, header, *nbest = capsys.readouterr().out.splitlines()
    assert (formula, pretty, header) == ("F flag", "◇flag", "n-best (log-probability):")
    assert nbest[0].split() == [nbest[0].split()[0], "F", "flag"] and len(nbest) <= 10
    assert main(["do", "not", "go", "to", "the", "flag"]) == 0
    assert "cannot express negation" in capsys.readouterr().err


def test_json_lines_from_bytes_that_are_not_utf8(monkeypatch, capsys):
    stdin = io.TextIOWrapper(io.BytesIO(b"go \xff\neventually take the apple\r\n\n"))
    monkeypatch.setattr("sys.stdin", stdin)
    assert main([]) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [r["sentence"] for r in rows] == ["go \ufffd", "eventually take the apple", ""]
    assert rows[0]["note"].startswith(INVALID_UTF8) and "note" not in rows[1]
    assert rows[1]["formula"] == "F apple" and rows[1]["nbest"][0]["formula"] == "F apple"
    assert {"decoded", "guess", "negation_unsupported"} <= set(rows[1])


def test_real_stdin_with_invalid_utf8_writes_valid_utf8():
    out = subprocess.run([sys.executable, "-m", "ltl_torchrl.parse"], input=b"go \xff\n",
                         capture_output=True, check=True, timeout=120).stdout
    (row,) = [json.loads(line) for line in out.decode("utf-8").splitlines()]  # strict decode
    assert row["sentence"] == "go \ufffd" and INVALID_UTF8 in row["note"]


def test_execute_on_a_random_map_writes_the_gif(tmp_path, capsys):
    gif = tmp_path / "apple.gif"
    assert main(["eventually take the apple", "--execute", "--seed", "3", "--gif", str(gif)]) == 0
    out = capsys.readouterr().out
    assert "map (random, seed 3;" in out and "a=apple" in out
    verdict = next(line for line in out.splitlines() if line.startswith("success"))
    steps = int(verdict.split("after ")[1].split()[0])
    with Image.open(gif) as image:
        assert image.n_frames == steps + 1 and image.size[0] == 7 * 32


def test_execute_on_a_map_file(tmp_path, capsys):
    path = tmp_path / "map.json"
    path.write_text(json.dumps(Map(agent=(3, 3), facing="down",
                                   objects={"apple": (1, 3)}).to_json()))
    assert main(["eventually take the apple", "--execute", "--map", str(path)]) == 0
    out = capsys.readouterr().out
    assert "actions: up use" in out and "success: F apple satisfied after 2 steps" in out
    path.write_text("{}")
    assert main(["eventually take the apple", "--execute", "--map", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and len(err.splitlines()) == 1
