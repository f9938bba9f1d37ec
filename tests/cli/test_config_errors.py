"""``python -m ltl_torchrl.trainer``: invalid configs fail at start with one readable line, not
a traceback; the removed stages (``data``, ``eval``, ``report``: ``python -m ltl_torchrl.data
generate`` and ``python -m ltl_torchrl.eval`` are their one command) are unknown."""

import subprocess
import sys

import pytest

from ltl_torchrl.cli.stages import run_stage
from ltl_torchrl.train.common import ConfigError


@pytest.mark.parametrize(
    "cfg, message",
    [
        ({"bogus": 1}, "invalid data config at 'bogus': Key 'bogus' not in 'DataConfig'"),
        ({"num_commands": "many"}, "at 'num_commands': Value 'many' of type 'str' could not"),
    ],
)
def test_schema_rejects_unknown_keys_and_wrong_types(tmp_path, cfg, message):
    """The pipeline's data section, checked before any step runs."""
    with pytest.raises(ConfigError, match=message):
        run_stage("pipeline", {"data": {"out": str(tmp_path / "d"), **cfg}})
    assert not (tmp_path / "d").exists()


@pytest.mark.parametrize("stage", ["plannr", "data", "eval", "report"])
def test_unknown_stage(stage):
    with pytest.raises(ConfigError, match=f"unknown stage '{stage}'; expected one of "
                                          "planner, parser, pipeline"):
        run_stage(stage, {})


def test_cli_prints_one_error_line_and_exits_2(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "ltl_torchrl.trainer", f"data.out={tmp_path}",
         "+data.num_comands=3"],
        capture_output=True, text=True, timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip() == "error: invalid data config at 'num_comands': " \
        "Key 'num_comands' not in 'DataConfig'"
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize("args, message", [
    (["--config-name", "parser_weak", "weak.bogus=1"],
     "error: Could not override 'weak.bogus'. To append to your config use +weak.bogus=1"),
    (["--config-name", "nope"], "error: Cannot find primary config 'nope'."),
    # the removed stages: one command per verb (python -m ltl_torchrl.data / .eval)
    (["--config-name", "data"], "error: Cannot find primary config 'data'."),
    (["--config-name", "eval"], "error: Cannot find primary config 'eval'."),
    (["--config-name", "report"], "error: Cannot find primary config 'report'."),
    (["--config-name", "parser", "method=maml"], "error: In 'parser': Could not find "
     "'method/maml' (available options in 'method': iml, reinforce, seq2seq, supervised)"),
])
def test_a_bad_override_is_one_error_line_not_hydras_report(args, message):
    proc = subprocess.run([sys.executable, "-m", "ltl_torchrl.trainer", *args],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
    assert proc.stderr.startswith(message), proc.stderr
