"""``python -m ltl_torchrl.eval planner``: JSON results, per-class rates, clean input errors."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from ltl_torchrl.eval.__main__ import main
from ltl_torchrl.models import CompositionalPlanner, save_planner

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    path = tmp_path_factory.mktemp("ckpt") / "planner.pt"
    torch.manual_seed(0)
    save_planner(CompositionalPlanner(obs_hidden=16, rnn_hidden=16, out_state=8), path)
    return path


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_cli_prints_json_with_per_class_rates(checkpoint, tmp_path):
    formulas = write(tmp_path / "f.txt", "F apple\n# a comment\n\nG F tree\nF (pear & F house)\n")
    out = subprocess.run(
        [sys.executable, "-m", "ltl_torchrl.eval", "planner", "--checkpoint", str(checkpoint),
         "--formulas", str(formulas), "--episodes", "3", "--seed", "1", "--json"],
        cwd=REPO, env={**os.environ, "OMP_NUM_THREADS": "1"}, capture_output=True, text=True,
        timeout=180)
    assert out.returncode == 0, out.stderr[-2000:]
    result = json.loads(out.stdout)
    assert result["episodes"] == 9 and result["oracle_success_rate"] == 1.0
    assert set(result["per_class"]) == {"guarantee", "recurrence", "sequence"}  # ltl.construction
    assert all(r["episodes"] == 3 for r in result["per_class"].values())
    for rate in [result["success_rate"], result["random_success_rate"],
                 *(r["success_rate"] for r in result["per_class"].values())]:
        assert 0.0 <= rate <= 1.0


def test_split_file_uses_its_demo_maps(checkpoint, tmp_path, capsys):
    m1 = {"agent": [3, 3], "facing": "down", "objects": {"apple": [1, 3]}}
    m2 = {"agent": [0, 0], "facing": "up", "objects": {"apple": [6, 6], "tree": [3, 3]}}
    lines = [{"formula": "F apple", "class": "guarantee", "demos": [{"map": m1}, {"map": m2}]},
             {"formula": "F tree", "demos": [{"map": m2}]}]
    split = write(tmp_path / "test.jsonl", "".join(json.dumps(x) + "\n" for x in lines))
    assert main(["planner", "--checkpoint", str(checkpoint), "--split", str(split),
                 "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["episodes"] == 3
    assert result["per_class"]["guarantee"]["episodes"] == 3  # F tree: syntactic class
    assert main(["planner", "--checkpoint", str(checkpoint), "--split", str(split),
                 "--episodes", "1"]) == 0
    table = capsys.readouterr().out
    assert "planner" in table and "random" in table and "oracle" in table


def test_window_expert_column(checkpoint, tmp_path, capsys):
    """``--window-expert`` adds the window-limited expert's rates: on F apple with the apple in
    view it walks the oracle's path; the untrained planner does not."""
    m1 = {"agent": [3, 3], "facing": "down", "objects": {"apple": [1, 3]}}
    m2 = {"agent": [0, 0], "facing": "up", "objects": {"apple": [2, 2], "tree": [3, 3]}}
    lines = [{"formula": "F apple", "class": "guarantee", "demos": [{"map": m1}, {"map": m2}]}]
    split = write(tmp_path / "test.jsonl", "".join(json.dumps(x) + "\n" for x in lines))
    argv = ["planner", "--checkpoint", str(checkpoint), "--split", str(split)]
    assert main([*argv, "--window-expert", "4", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["window_expert_success_rate"] == 1.0
    assert result["per_class"]["guarantee"]["window_expert"] == 1.0
    assert main([*argv, "--window-expert", "4"]) == 0
    assert "window expert" in capsys.readouterr().out
    assert "window-expert" in _error(capsys, [*argv, "--window-expert", "-1"])


def _error(capsys, argv):
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("error: "), err
    return err[0]


def test_input_errors_are_one_line_and_exit_2(checkpoint, tmp_path, capsys):
    good = write(tmp_path / "ok.txt", "F apple\n")
    bad = write(tmp_path / "bad.txt", "F apple\nF (apple &\n")
    msg = _error(capsys, ["planner", "--checkpoint", str(tmp_path / "nope.pt"),
                          "--formulas", str(good)])
    assert "does not exist" in msg
    msg = _error(capsys, ["planner", "--checkpoint", str(checkpoint), "--formulas", str(bad)])
    assert f"{bad}:2:" in msg and "cannot parse" in msg
    msg = _error(capsys, ["planner", "--checkpoint", str(checkpoint),
                          "--formulas", str(tmp_path / "missing.txt")])
    assert "does not exist" in msg
    split = write(tmp_path / "s.jsonl", '{"formula": "F apple"}\n')
    msg = _error(capsys, ["planner", "--checkpoint", str(checkpoint), "--split", str(split)])
    assert f"{split}:1:" in msg and "demos" in msg


@pytest.mark.parametrize("line, words", [
    ("(" * 600 + "apple" + ")" * 600, "parentheses nested more than 128 deep"),
    (" & ".join(["apple"] * 5000), "formula longer than 128 symbols"),
])
def test_huge_formula_lines_are_one_error_line(checkpoint, tmp_path, capsys, line, words):
    """Lines past the parser's size limit (a RecursionError traceback before) are one line."""
    formulas = write(tmp_path / "deep.txt", f"F apple\n{line}\n")
    msg = _error(capsys, ["planner", "--checkpoint", str(checkpoint), "--formulas",
                          str(formulas)])
    assert f"{formulas}:2: cannot parse formula" in msg and words in msg and len(msg) < 400


def test_foreign_or_mismatched_checkpoints_are_refused(checkpoint, tmp_path, capsys):
    formulas = write(tmp_path / "ok.txt", "F apple\n")
    foreign = tmp_path / "parser.pt"
    torch.save({"kind": "parser", "state_dict": {}}, foreign)
    msg = _error(capsys, ["planner", "--checkpoint", str(foreign), "--formulas", str(formulas)])
    assert "not a usable planner checkpoint" in msg
    # weights of one architecture under the config of another
    ckpt = torch.load(checkpoint, weights_only=True)
    ckpt["planner_config"]["rnn_hidden"] = 32
    mismatched = tmp_path / "mismatched.pt"
    torch.save(ckpt, mismatched)  # edited under its old checksum: refused as corrupted
    msg = _error(capsys, ["planner", "--checkpoint", str(mismatched), "--formulas",
                          str(formulas)])
    assert "is corrupted" in msg
    del ckpt["sha256"]  # a file without a checksum (as before checksums) is read
    torch.save(ckpt, mismatched)
    msg = _error(capsys, ["planner", "--checkpoint", str(mismatched), "--formulas",
                          str(formulas)])
    assert "another architecture" in msg
    garbage = write(tmp_path / "garbage.pt", "not a torch file")
    msg = _error(capsys, ["planner", "--checkpoint", str(garbage), "--formulas", str(formulas)])
    assert "garbage.pt" in msg


def test_learning_curve_of_an_imitation_only_run_is_per_epoch(tmp_path, capsys):
    """A run of imitation epochs only (no RL frames) gets its per-epoch curve; a directory
    without planner scalars is one clear error."""
    run = tmp_path / "bc"
    scalars = run / "csv" / "bc" / "scalars" / "imitation"
    scalars.mkdir(parents=True)
    for name, values in {"eval_classes": [0.5, 0.8], "eval_general": [0.4, 0.7],
                         "loss_imitation": [1.2, 0.6]}.items():
        write(scalars / f"{name}.csv", "".join(f"{i + 1},{v}\n" for i, v in enumerate(values)))
    out = tmp_path / "curve.png"
    assert main(["planner-curve", "--run", str(run), "--out", str(out)]) == 0
    assert out.stat().st_size > 1000
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["planner-curve", "--run", str(empty), "--out", str(out)]) == 2
    assert "no logged scalars" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["planner", "planner-wide", "planner-narrow", "planner-nomemory",
                                  "planner-everyday"])
def test_committed_planners_reproduce_the_success_recorded_beside_them(name):
    """``checkpoints/<name>.pt`` on the 800-episode held-out set (and, for a planner trained on
    the everyday constructions, on their set) gives, greedily, the per-class rates its ``.json``
    recorded when it was exported (so env, memory or planner changes that alter a released
    planner's behaviour show here)."""
    from ltl_torchrl.eval.planner import evaluate_items, items_from_split, load_checkpoint_planner

    recorded = json.loads((REPO / "checkpoints" / f"{name}.json").read_text())["metrics"]
    net = load_checkpoint_planner(REPO / "checkpoints" / f"{name}.pt")
    assert net.uses_memory == (name != "planner-nomemory")
    sets = ["planner_heldout"] + ["planner_heldout_constructions"] * ("eval/avoid" in recorded)
    for split in sets:
        result = evaluate_items(net, items_from_split(REPO / f"checkpoints/{split}.jsonl", None),
                                seed=2020)
        for cls, row in result["per_class"].items():
            assert row["success_rate"] == pytest.approx(recorded[f"eval/{cls}"], abs=1e-9), cls
    if name == "planner-everyday":  # the construction targets (docs/planner.md)
        assert recorded["eval/avoid"] >= 0.9 and recorded["eval/sequence"] >= 0.9


def test_the_constructions_set_holds_100_held_out_items_of_each_construction():
    """``checkpoints/planner_heldout_constructions.jsonl`` (docs/planner.md "Held-out sets"):
    each item's class is its shape, each formula distinct and held out of planner training."""
    from ltl_torchrl.eval.planner import items_from_split
    from ltl_torchrl.ltl import construction, parse
    from ltl_torchrl.train.planner.utils import EnvConfig, is_heldout

    items = items_from_split(REPO / "checkpoints/planner_heldout_constructions.jsonl", None)
    formulas = [parse(it.formula) for it in items]
    assert [it.cls for it in items] == ["sequence"] * 100 + ["until"] * 100 + ["avoid"] * 100
    assert [construction(f) for f in formulas] == [it.cls for it in items]
    assert len(set(formulas)) == 300
    assert all(is_heldout(f, EnvConfig().heldout_fraction) for f in formulas)
