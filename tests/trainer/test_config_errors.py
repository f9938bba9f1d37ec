"""Invalid configs fail at start with one readable line, not a traceback."""

import subprocess
import sys

import pytest

from ltl_torchrl.trainer.common import ConfigError
from ltl_torchrl.trainer.stages import run_stage


@pytest.mark.parametrize(
    "cfg, message",
    [
        ({"bogus": 1}, "invalid data config at 'bogus': Key 'bogus' not in 'Config'"),
        ({"num_commands": "many"}, "at 'num_commands': Value 'many' of type 'str' could not"),
    ],
)
def test_schema_rejects_unknown_keys_and_wrong_types(cfg, message):
    with pytest.raises(ConfigError, match=message):
        run_stage("data", cfg)


def test_unknown_stage():
    with pytest.raises(ConfigError, match="unknown stage 'plannr'"):
        run_stage("plannr", {})


def test_cli_prints_one_error_line_and_exits_2(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "ltl_torchrl.trainer", "--config-name", "data",
         f"out={tmp_path}", "+num_comands=3"],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip() == "error: invalid data config at 'num_comands': " \
        "Key 'num_comands' not in 'Config'"
    assert "Traceback" not in proc.stderr


def test_data_stage_generates_then_reuses(tmp_path, capsys):
    out = run_stage("data", {"out": str(tmp_path / "d"), "num_commands": 12, "demos": 1})
    first = (out / "train.jsonl").read_bytes()
    run_stage("data", {"out": str(out), "num_commands": 12, "demos": 1})
    assert "reusing" in capsys.readouterr().out
    assert (out / "train.jsonl").read_bytes() == first and len(first.splitlines()) >= 7


@pytest.mark.parametrize("args, message", [
    (["--config-name", "parser_weak", "weak.bogus=1"],
     "error: Could not override 'weak.bogus'. To append to your config use +weak.bogus=1"),
    (["--config-name", "nope"], "error: Cannot find primary config 'nope'."),
])
def test_a_bad_override_is_one_error_line_not_hydras_report(args, message):
    proc = subprocess.run([sys.executable, "-m", "ltl_torchrl.trainer", *args],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
    assert proc.stderr.startswith(message), proc.stderr
