"""Planner training with potential-based reward shaping (``env.shaping``): the env gets the
learner's discount (unless given) and the logged success rate is the task's."""

import csv

import torch
from omegaconf import OmegaConf

from ltl_torchrl.models import CompositionalPlanner
from ltl_torchrl.train.planner.pretrain import Config, run
from ltl_torchrl.train.planner.state import episode_stats
from ltl_torchrl.train.planner.utils import EnvConfig, make_env


def tiny(root, name, **overrides) -> Config:
    cfg = Config()
    cfg.env.formulas = ["F (apple & F orange)", "F apple"]
    cfg.env.n_envs = 4
    cfg.env.max_nodes = 16
    cfg.collector.frames_per_batch = 4 * 8
    cfg.train.total_frames = 4 * 8 * 3
    cfg.eval.per_class = cfg.eval.general = cfg.eval.interval = 0
    cfg.logger.wandb = False
    cfg.run.root, cfg.run.name = str(root), name
    for key, value in overrides.items():
        group, field = key.split(".")
        setattr(getattr(cfg, group), field, value)
    return cfg


def _column(path):
    with open(path) as fh:
        return [float(row[1]) for row in csv.reader(fh)]


def test_shaping_gamma_defaults_to_the_learners_and_task_reward_is_logged(tmp_path):
    cfg = tiny(tmp_path, "shaped", **{"env.shaping": 0.5, "loss.gamma": 0.8})
    assert cfg.env.shaping_gamma is None
    summary = run(cfg)
    assert summary["iteration"] == 3
    saved = OmegaConf.load(tmp_path / "shaped" / "config.yaml")
    assert saved.env.shaping_gamma == 0.8 and saved.env.shaping == 0.5
    scalars = tmp_path / "shaped" / "csv" / "shaped" / "scalars" / "train"
    task = _column(scalars / "task_reward.csv")
    shaped = _column(scalars / "reward.csv")
    assert len(task) == 3 and task != shaped
    # without shaping there is no separate task reward
    run(tiny(tmp_path, "plain"))
    assert not (tmp_path / "plain" / "csv" / "plain" / "scalars" / "train"
                / "task_reward.csv").exists()


def test_episode_stats_count_task_successes_not_positive_shaped_rewards():
    net = CompositionalPlanner()
    env = make_env(EnvConfig(n_envs=16, max_nodes=16, formulas=["F apple"], shaping=3.0,
                             shaping_gamma=0.9), net.config, seed=0)
    torch.manual_seed(0)
    data = env.rollout(20, break_when_any_done=False)  # random actions, [16, 20]
    nxt = data["next"]
    done = nxt["done"].squeeze(-1)
    task = nxt["task_reward"].squeeze(-1)[done]
    assert (task < 0).any() and (nxt["reward"].squeeze(-1)[done][task < 0] > 0).any(), \
        "with a large coefficient some failures have a positive shaped reward"
    stats = episode_stats(data)
    assert stats["train/success_rate"] == (task > 0).float().mean().item()
