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
    found: dict[int, list[int]] = {}  # task -> the actions of its first finished episode
    steps: dict[tuple[int, int], dict[int, int]] = {}  # (task, episode) -> {step: action}
    for k, batch in enumerate(collector):
        flat = batch.reshape(-1)
        frames = zip(flat["task"].tolist(), flat["collector", "traj_ids"].tolist(),
                     flat["next", "world", "steps"].tolist(), flat["action"].tolist(),
                     flat["next", "done"].reshape(-1).tolist(), strict=True)
        for task, episode, t, a, done in frames:
            if task in found:
                continue
            taken = steps.setdefault((task, episode), {})
            taken[t - 1] = a
            if done:
                found[task] = [taken[i] for i in range(len(taken))]
                del steps[task, episode]
        if len(found) == n or k + 1 >= max_batches:
            break
    if len(found) < n:
        raise RuntimeError(f"DAgger: {n - len(found)} of {n} tasks had no finished episode "
                           f"after {max_batches} batches")
    action = torch.zeros(n, horizon, dtype=torch.int64)
    for task, taken in found.items():
        action[task, : len(taken)] = torch.tensor(taken, dtype=torch.int64)
    return action, torch.tensor([len(found[i]) for i in range(n)], dtype=torch.int64)


def collect_executions(cfg: Config, net: CompositionalPlanner, demos: TensorDict, seed: int
                       ) -> tuple[Tensor, Tensor]:
    """``(action [n, horizon], length [n])``: the planner's executions of the (formula, map)
    pairs of the ``n`` ``demos`` rows, collected by ``collector.kind`` (greedy when
    ``dagger.greedy``, else sampled), each worker's env seeded from ``seed``."""
    horizon = cfg.env.horizon
    workers = 1 if cfg.collector.kind == "single" else cfg.collector.num_workers
    maps = layout_to_maps(*(demos[k] for k in ("grid", "agent", "facing")))
    formulas = [parse(f) for f in demos["formula_text"]]
    n_envs = max(1, min(cfg.env.n_envs, math.ceil(len(demos) / workers)))
    fns = [functools.partial(task_env, cfg.env, net.config, maps[i::workers],
                             formulas[i::workers], range(len(demos))[i::workers], n_envs,
                             1000 * seed + i) for i in range(workers)]
    policy = TensorDictSequential(*make_planner_actor_critic(net, cfg.env.max_nodes).module)
    collect = dataclasses.replace(cfg.collector, frames_per_batch=n_envs * workers * horizon)
    explore = ExplorationType.DETERMINISTIC if cfg.dagger.greedy else ExplorationType.RANDOM
    was_training = net.training
    net.eval()
    try:
        with torch.random.fork_rng(devices=[]), torch.no_grad():
            collector = make_collector(collect, fns[0] if workers == 1 else fns, policy,
                                       exploration_type=explore)
            try:
                rounds = math.ceil(len(demos) / (n_envs * workers)) + 1  # episodes per row
                return executions(collector, len(demos), horizon, 2 * rounds)
            finally:
                collector.shutdown()
    finally:
        net.train(was_training)


def dagger_rows(cfg: Config, net: CompositionalPlanner, demos: TensorDict, seed: int,
                chunk: int = 2048) -> TensorDict:
    """The planner's executions of the tasks of ``demos`` rows (:func:`collect_executions`),
    labelled at every state they visit by ``dagger.expert`` (:func:`expert_labels`, ``chunk``
    rows at a time). Rows in the format of
    :func:`~ltl_torchrl.train.planner.utils.make_demos`, for DAgger (Ross et al., 2011)."""
    d = cfg.dagger
    rows = demos.clone()
    rows["action"], rows["length"] = collect_executions(cfg, net, demos, seed)
    formulas = [parse(f) for f in demos["formula_text"]]
    cache = TransitionCache()
    labels = [expert_labels(rows[lo: lo + chunk], formulas[lo: lo + chunk], d.expert,
                            d.samples, seed + lo, cache, cfg.env.horizon, d.position)
              for lo in range(0, len(rows), chunk)]
    rows["optimal"] = torch.cat([o for o, _ in labels])
    rows["distance"] = torch.cat([t for _, t in labels])
    return rows
