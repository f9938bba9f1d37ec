"""Planner A2C training: it learns an easy task, resumes exactly where it stopped (also after a
SIGKILL), refuses a checkpoint of another architecture, and runs with two collector workers."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from ltl_torchrl.ltl import parse
from ltl_torchrl.models import CompositionalPlanner
from ltl_torchrl.trainer.checkpoint import CheckpointError, load_checkpoint
from ltl_torchrl.trainer.common import ConfigError
from ltl_torchrl.trainer.planner import Config, run
from ltl_torchrl.trainer.planner_utils import (
    EnvConfig,
    EvalItem,
    TrainingFormulas,
    draw_feasible_maps,
    is_heldout,
    run_episodes,
    uniform_policy,
)

REPO = Path(__file__).resolve().parents[2]


def tiny(root, name="tiny", iterations=2, n_envs=4, steps=4, **overrides) -> Config:
    """A few-second config: one formula, tiny batches, no held-out sets, CSV logging only."""
    cfg = Config()
    cfg.env.formulas = ["F apple"]
    cfg.env.n_envs = n_envs
    cfg.env.max_nodes = 8
    cfg.collector.frames_per_batch = n_envs * steps
    cfg.train.total_frames = n_envs * steps * iterations
    cfg.eval.per_class = cfg.eval.general = cfg.eval.interval = 0
    cfg.logger.wandb = False
    cfg.run.root, cfg.run.name, cfg.run.checkpoint_interval = str(root), name, 1
    for key, value in overrides.items():
        group, field = key.split(".")
        setattr(getattr(cfg, group), field, value)
    return cfg


def greedy_success(state_dict, items, config=None):
    net = CompositionalPlanner(config)
    net.load_state_dict(state_dict)
    return sum(run_episodes(net, items)[0]) / len(items)


def test_training_learns_an_easy_task_a_random_policy_does_not_solve(tmp_path):
    """``F tree`` (stand next to the tree): greedy success after ~100 small updates is far above
    the initial planner's and the uniform random policy's on the same 64 feasible maps."""
    torch.manual_seed(0)
    maps = draw_feasible_maps([parse("F tree")] * 64, torch.Generator().manual_seed(1))
    items = [EvalItem("F tree", "guarantee", m) for m, _ in filter(None, maps)]
    cfg = tiny(tmp_path, iterations=100, n_envs=16, steps=8, **{
        "env.formulas": ["F tree"], "optim.name": "adam", "optim.lr": 1e-2,
        "loss.entropy_coeff": 0.01, "loss.normalize_advantage": True, "loss.bptt": False,
        "run.checkpoint_interval": 1000})
    random_rate = sum(run_episodes(uniform_policy(CompositionalPlanner().config), items,
                                   greedy=False, seed=0)[0]) / len(items)
    initial = greedy_success(CompositionalPlanner().state_dict(), items)
    summary = run(cfg)
    trained = greedy_success(load_checkpoint(tmp_path / "tiny" / "checkpoint.pt")["state_dict"],
                             items)
    assert summary["iteration"] == 100
    assert trained >= 0.7 and trained > random_rate + 0.25 and trained > initial + 0.25, (
        trained, random_rate, initial)
