"""DAgger rounds on the collector factory (docs/spec.md §4.4): the planner executes
demonstration tasks in :class:`~ltl_torchrl.envs.task_list.TaskListEnv` s, built inside each
worker of ``collector.kind``, and the expert labels every state the executions visit.

Worker ``i`` of ``W`` replays every ``W``-th task; a task's execution is its first finished
episode in the batches (``task`` names it, ``("collector", "traj_ids")`` tells episodes apart).
Sampled actions come from each env constructor's seeded torch generator, so a round is the
same for a given seed and worker count, and the trainer's own random stream is left alone.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Sequence

import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictSequential
from torch import Tensor
from torchrl.envs import ExplorationType

from ltl_torchrl.collectors import make_collector
from ltl_torchrl.data.product import TransitionCache
from ltl_torchrl.envs.maps import Map, layout_to_maps
from ltl_torchrl.envs.task_list import TaskListEnv
from ltl_torchrl.ltl import Formula, parse
from ltl_torchrl.models.planner import CompositionalPlanner
from ltl_torchrl.models.planner_arch import PlannerConfig
from ltl_torchrl.models.planner_modules import make_planner_actor_critic
from ltl_torchrl.train.planner.config import Config
from ltl_torchrl.train.planner.utils import EnvConfig, expert_labels, make_env


def task_env(cfg: EnvConfig, planner: PlannerConfig, maps: Sequence[Map],
             formulas: Sequence[Formula], ids: Sequence[int], n_envs: int, seed: int):
    """The training env (:func:`make_env`) over a :class:`TaskListEnv` of grounded tasks; also
    seeds the process's torch generator, which samples the policy's actions in a worker."""
    torch.manual_seed(seed)
    tasks = TaskListEnv(maps, formulas, ids=ids, ground=False, batch_size=[n_envs],
                        horizon=cfg.horizon, seed=seed, memory=planner.memory_hidden > 0)
    return make_env(cfg, planner, tasks=tasks)


def executions(collector, n: int, horizon: int, max_batches: int) -> tuple[Tensor, Tensor]:
    """``(action [n, horizon], length [n])``: for each task ``0..n-1`` the actions of its first
    finished episode in the ``collector``'s batches (``RuntimeError`` if some task has none
    after ``max_batches``)."""
    action = torch.zeros(n, horizon, dtype=torch.int64)
    length = torch.full((n,), -1, dtype=torch.int64)
    steps: dict[tuple[int, int], dict[int, int]] = {}
    for k, batch in enumerate(collector):
        flat = batch.reshape(-1)
        frames = zip(flat["task"].tolist(), flat["collector", "traj_ids"].tolist(),
                     flat["next", "world", "steps"].tolist(), flat["action"].tolist(),
                     flat["next", "done"].reshape(-1).tolist(), strict=True)
        for task, traj, t, a, done in frames:
            if length[task] >= 0:
                continue
            taken = steps.setdefault((task, traj), {})
            taken[t - 1] = a
            if done:
                length[task] = len(taken)
                action[task, : len(taken)] = torch.tensor([taken[i] for i in range(len(taken))])
                del steps[task, traj]
        if bool((length >= 0).all()):
            return action, length
        if k + 1 >= max_batches:
            break
    raise RuntimeError(f"DAgger: {int((length < 0).sum())} of {n} tasks had no finished "
                       f"episode after {max_batches} batches")


def dagger_rows(cfg: Config, net: CompositionalPlanner, demos: TensorDict, seed: int,
                chunk: int = 2048) -> TensorDict:
    """The planner's own executions of the (formula, map) pairs of ``demos`` rows, collected by
    ``collector.kind`` (greedy when ``dagger.greedy``, else sampled), labelled at every state
    they visit by ``dagger.expert`` (:func:`expert_labels`, ``chunk`` rows at a time). Rows in
    the format of :func:`~ltl_torchrl.train.planner.utils.make_demos`, for DAgger (Ross et al.,
    2011)."""
    d, horizon = cfg.dagger, cfg.env.horizon
    workers = 1 if cfg.collector.kind == "single" else cfg.collector.num_workers
    maps = layout_to_maps(*(demos[k] for k in ("grid", "agent", "facing")))
    formulas = [parse(f) for f in demos["formula_text"]]
    n_envs = max(1, min(cfg.env.n_envs, math.ceil(len(demos) / workers)))
    fns = [functools.partial(task_env, cfg.env, net.config, maps[i::workers],
                             formulas[i::workers], range(len(demos))[i::workers], n_envs,
                             1000 * seed + i) for i in range(workers)]
    policy = TensorDictSequential(*make_planner_actor_critic(net, cfg.env.max_nodes).module)
    collect = dataclasses.replace(cfg.collector, frames_per_batch=n_envs * workers * horizon)
    was_training = net.training
    net.eval()
    with torch.random.fork_rng(devices=[]), torch.no_grad():
        collector = make_collector(
            collect, fns[0] if workers == 1 else fns, policy,
            exploration_type=ExplorationType.DETERMINISTIC if d.greedy else ExplorationType.RANDOM)
        try:
            rounds = math.ceil(len(demos) / (n_envs * workers)) + 1  # episodes per row
            action, length = executions(collector, len(demos), horizon, 2 * rounds)
        finally:
            collector.shutdown()
    net.train(was_training)
    rows = demos.clone()
    rows["action"], rows["length"] = action, length
    cache = TransitionCache()
    labels = [expert_labels(rows[lo: lo + chunk], formulas[lo: lo + chunk], d.expert,
                            d.samples, seed + lo, cache, horizon, d.position)
              for lo in range(0, len(rows), chunk)]
    rows["optimal"] = torch.cat([o for o, _ in labels])
    rows["distance"] = torch.cat([t for _, t in labels])
    return rows
