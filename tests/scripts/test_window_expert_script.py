"""``scripts/window_expert.py``: the planner beside the window-limited expert, with and without
memory, as a markdown table."""

import json
import os
import subprocess
import sys
from pathlib import Path

import torch

from ltl_torchrl.models import CompositionalPlanner, save_planner

REPO = Path(__file__).resolve().parents[2]


def test_table_rows_per_set(tmp_path):
    torch.manual_seed(0)
    ckpt = tmp_path / "planner.pt"
    save_planner(CompositionalPlanner(obs_hidden=8, rnn_hidden=8, out_state=4), ckpt)
    in_view = {"agent": [3, 3], "facing": "down", "objects": {"apple": [1, 3]}}
    lines = [{"formula": "F apple", "class": "guarantee", "demos": [{"map": in_view}] * 2},
             {"formula": "F (apple & F tree)", "class": "general", "demos": [
                 {"map": {"agent": [0, 0], "facing": "up",
                          "objects": {"apple": [2, 2], "tree": [6, 5]}}}]}]
    split = tmp_path / "split.jsonl"
    split.write_text("".join(json.dumps(x) + "\n" for x in lines))
    out = subprocess.run(
        [sys.executable, "scripts/window_expert.py", "--split", str(split), "--checkpoint",
         str(ckpt), "--maps", "4"], cwd=REPO, env={**os.environ, "OMP_NUM_THREADS": "1"},
        capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
            for line in out.stdout.splitlines() if line.startswith("| ") and "%" in line}
    assert set(rows) == {"guarantee", "general", "classes", "all"}
    assert rows["guarantee"][1:] == ["100.0 %", "100.0 %"]  # apple in view: both experts
