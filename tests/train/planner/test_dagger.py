"""DAgger rounds on the collector factory (``train/planner/dagger.py``)."""

import pytest
import torch

from ltl_torchrl.envs import CraftTaskEnv
from ltl_torchrl.envs.maps import layout_to_maps
from ltl_torchrl.ltl import parse
from ltl_torchrl.models import CompositionalPlanner
from ltl_torchrl.train.planner.config import Config
from ltl_torchrl.train.planner.dagger import dagger_rows
from ltl_torchrl.train.planner.utils import make_demos


@pytest.fixture(scope="module")
def setup():
    cfg = Config()
    cfg.env.formulas = ["F apple", "F (tree & F pear)"]
    cfg.env.n_envs, cfg.env.max_nodes, cfg.env.horizon = 4, 12, 12
    torch.manual_seed(0)
    return cfg, CompositionalPlanner(cfg.model.planner()), make_demos(cfg.env, 10, seed=0)


def replay_ends(cfg, rows) -> list[int]:
    """The step at which each row's episode ends when its actions are replayed from its map."""
    env = CraftTaskEnv(ground=False, batch_size=[len(rows)], horizon=cfg.env.horizon, seed=0)
    td = env.reset(maps=layout_to_maps(rows["grid"], rows["agent"], rows["facing"]),
                   formulas=[parse(f) for f in rows["formula_text"]])
    ends = [0] * len(rows)
    for t in range(cfg.env.horizon):
        td["action"] = rows["action"][:, t]
        td = env.step(td)["next"]
        for i, done in enumerate(td["done"].reshape(-1).tolist()):
            if done and not ends[i]:
                ends[i] = t + 1
    return ends


def test_executions_are_whole_episodes_of_their_tasks(setup):
    """Each row is the planner's episode on its own task, stitched across batches (4 envs,
    10 tasks): its actions, replayed from its map, end the episode at its length; a label
    wherever a distance is."""
    cfg, net, demos = setup
    rows = dagger_rows(cfg, net, demos, seed=3)
    assert list(rows["formula_text"]) == list(demos["formula_text"])
    assert replay_ends(cfg, rows) == rows["length"].tolist()
    assert ((rows["length"] >= 1) & (rows["length"] <= cfg.env.horizon)).all()
    assert (rows["optimal"].any(-1) == (rows["distance"] > 0)).all()


def test_sampled_rounds_are_seeded_and_leave_the_trainers_stream_alone(setup):
    cfg, net, demos = setup
    torch.manual_seed(5)
    expected = torch.rand(3)
    torch.manual_seed(5)
    a = dagger_rows(cfg, net, demos, seed=1)
    assert torch.equal(torch.rand(3), expected)
    b = dagger_rows(cfg, net, demos, seed=1)
    c = dagger_rows(cfg, net, demos, seed=2)
    assert torch.equal(a["action"], b["action"])
    assert not torch.equal(a["action"], c["action"])  # an untrained planner samples widely


@pytest.mark.parametrize("kind", ["multisync", "distributed"])
def test_greedy_rounds_on_two_workers_equal_the_single_process_round(setup, kind, monkeypatch):
    """Two workers (each building its task env from a picklable constructor, every other task)
    execute the same greedy episodes as one process."""
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    cfg, net, demos = setup
    cfg.dagger.greedy = True
    try:
        single = dagger_rows(cfg, net, demos, seed=0)
        cfg.collector.kind, cfg.collector.num_workers = kind, 2
        workers = dagger_rows(cfg, net, demos, seed=0)
    finally:
        cfg.dagger.greedy, cfg.collector.kind = False, "single"
    assert torch.equal(single["action"], workers["action"])
    assert torch.equal(single["length"], workers["length"])
    assert torch.equal(single["optimal"], workers["optimal"])
