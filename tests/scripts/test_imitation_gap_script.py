"""``scripts/imitation_gap.py``: a planner fitted to a few demonstrations imitates them better
than fresh ones from the same sampler, and the script reports that gap."""

import dataclasses
import os
import re
import subprocess
import sys
from pathlib import Path

import torch

from ltl_torchrl.losses.imitation import PlannerImitation
from ltl_torchrl.models import CompositionalPlanner, save_planner
from ltl_torchrl.train.checkpoint import save_checkpoint
from ltl_torchrl.train.planner.utils import EnvConfig, make_demos

REPO = Path(__file__).resolve().parents[2]


def test_overfitted_planner_shows_a_gap(tmp_path):
    torch.manual_seed(0)
    env = EnvConfig(max_nodes=32)
    demos = make_demos(env, 24, seed=5)
    save_checkpoint(tmp_path / "demos.pt", {"kind": "planner_demos", "demos": demos,
                                            "key": {"env": dataclasses.asdict(env)}})
    net = CompositionalPlanner(obs_hidden=32, rnn_hidden=32, out_state=8)
    loss = PlannerImitation(net)
    optim = torch.optim.Adam(net.parameters(), lr=1e-2)
    for _ in range(60):  # memorise the 24 demonstrations
        optim.zero_grad()
        loss(demos)["loss_imitation"].backward()
        optim.step()
    save_planner(net, tmp_path / "planner.pt")
    out = subprocess.run(
        [sys.executable, "scripts/imitation_gap.py", "--checkpoint", str(tmp_path / "planner.pt"),
         "--demos", str(tmp_path / "demos.pt"), "--n", "24"],
        cwd=REPO, env={**os.environ, "OMP_NUM_THREADS": "1"}, capture_output=True, text=True,
        timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    nll = dict(re.findall(r"(training|fresh) demonstrations: nll ([0-9.]+)", out.stdout))
    assert set(nll) == {"training", "fresh"}, out.stdout
    assert float(nll["training"]) < 0.5 * float(nll["fresh"])
