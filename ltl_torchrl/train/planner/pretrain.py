"""Pretrain the compositional planner: imitation of the oracle, then A2C/PPO (docs/spec.md §4).

    python -m ltl_torchrl.trainer --config-name planner [key=value ...]

The loop, in TorchRL's sota-implementations style (factories in :mod:`.utils`, the
losses in :mod:`ltl_torchrl.losses.a2c` and :mod:`ltl_torchrl.losses.imitation`)::

    for epoch in imitation.epochs:              # behaviour cloning (0 epochs: RL only)
        for batch in imitation_buffer(demos):   # replay buffer of oracle demonstrations,
                                                #   batches of similar lengths
                                                #   (imitation.labels=expert: relabelled)
            update(PlannerImitation(batch))     # teacher-forced NLL + critic regression
    for round in dagger.rounds:                 # DAgger: the planner executes tasks sampled
        data += dagger_rows(demos.sample())     #   from the demos (a collector of
                                                #   collector.kind over TaskListEnvs), the
        dagger.epochs x the epoch above on data #   oracle labels every state it visits, and
                                                #   imitation goes on over the aggregate
    for data in collector:                      # [N, T] frames of CraftTaskEnv episodes
        a2c.advantage(data)                     # no grad: values from stored states, GAE
        losses = update(data)                   # A2CLoss / ClipPPOLoss, row minibatches
        log(losses, episode statistics, fps)    # CSV + wandb (offline)
        every eval.interval: greedy success on the held-out sets
        every run.checkpoint_interval: atomic runs/<name>/checkpoint.pt

Restarting the same command continues from ``runs/<name>/checkpoint.pt`` (model, optimizer,
imitation epochs, iteration, frames, RNG states, training time; the demonstrations are cached
in ``runs/<name>/demos.pt``, the DAgger rows in ``runs/<name>/dagger.pt``); ``run.resume=false``
starts over. At the end the
planner is evaluated on the held-out sets (greedy planner, uniform random policy; the oracle
is 100% by construction) and, with ``run.export=PATH``, written as a ``load_planner`` file with
a ``.json`` summary beside it.
"""
from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path
from typing import Any

import torch
from omegaconf import OmegaConf
from tensordict import TensorDict

from ltl_torchrl.collectors.factory import make_collector
from ltl_torchrl.losses.a2c import LOSS_KEYS, PlannerA2C
from ltl_torchrl.losses.imitation import PlannerImitation
from ltl_torchrl.models.planner import CompositionalPlanner
from ltl_torchrl.train.checkpoint import save_checkpoint
from ltl_torchrl.train.common import ConfigError, run_dir, save_config, setup
from ltl_torchrl.train.loggers import make_loggers
from ltl_torchrl.train.planner.config import (
    Config,
    check_config,
    imitation_epochs,
    make_optimizer,
)
from ltl_torchrl.train.planner.imitation import (
    demo_buffer,
    imitate,
    initial_weights,
    minibatch_buffer,
)
from ltl_torchrl.train.planner.state import (
    Progress,
    episode_stats,
    evaluate,
    heldout_items,
    load_state,
    save_state,
    show_executions,
)
from ltl_torchrl.train.planner.utils import env_factory, make_actor_critic

__all__ = ["Config", "run"]


def run(cfg: Config) -> dict[str, Any]:
    """Train (or continue training) and return the final metrics."""
    check_config(cfg)
    if cfg.env.shaping_gamma is None:  # the shaping's discount is the learner's
        env = dataclasses.replace(cfg.env, shaping_gamma=cfg.loss.gamma)
        cfg = dataclasses.replace(cfg, env=env)
    check_export(cfg)
    setup(cfg.seed, cfg.threads)
    directory = run_dir(cfg.run.root, cfg.run.name)
    save_config(cfg, directory)
    ckpt_path = directory / "checkpoint.pt"

    planner_cfg = cfg.model.planner()
    actor_critic = make_actor_critic(planner_cfg, cfg.env.max_nodes)
    net: CompositionalPlanner = actor_critic.trunk.net
    params = list(actor_critic.parameters())
    optim = make_optimizer(cfg.optim, params)
    a2c = PlannerA2C(actor_critic, cfg.loss)

    progress = Progress()
    if cfg.run.resume and ckpt_path.is_file():
        progress = load_state(ckpt_path, net, optim)
        print(f"[planner] resumed from {ckpt_path} at iteration {progress.iteration}, "
              f"{progress.frames} frames", flush=True)
    elif cfg.model.init:
        net.load_state_dict(initial_weights(cfg.model.init, planner_cfg))
    items = heldout_items(cfg, directory)
    logger = make_loggers(cfg.logger, directory, cfg.run.name)

    def schedules() -> dict[str, float]:
        """Learning rate and entropy coefficient at the current point of the budget (frames or
        minutes, whichever is nearer its end)."""
        frac = progress.frames / max(cfg.train.total_frames, 1)
        if cfg.train.max_minutes:
            frac = max(frac, progress.elapsed / (60 * cfg.train.max_minutes))
        frac = min(frac, 1.0)
        lr = cfg.optim.lr * (1.0 - frac) if cfg.optim.anneal_lr else cfg.optim.lr
        for group in optim.param_groups:
            group["lr"] = lr
        coeff = cfg.loss.entropy_coeff
        if cfg.train.entropy_coeff_final is not None:
            coeff += frac * (cfg.train.entropy_coeff_final - coeff)
        a2c.loss_module.entropy_coeff.fill_(coeff)
        return {"train/lr": lr, "train/entropy_coeff": coeff}

    def update(losses: TensorDict, keys: tuple[str, ...], *extra: str,
               max_grad_norm: float = cfg.optim.max_grad_norm) -> TensorDict:
        """One gradient step on the sum of ``losses[keys]``; the detached losses."""
        total = sum(losses[k] for k in keys)
        optim.zero_grad(set_to_none=True)
        total.backward()
        grad_norm = torch.nn.utils.clip_grad_norm_(params, max_grad_norm)
        optim.step()
        return losses.select(*keys, *extra).detach().set("grad_norm", grad_norm)

    def checkpoint() -> None:
        save_state(ckpt_path, net, optim, progress, cfg)

    def out_of_budget() -> bool:
        minutes = cfg.train.max_minutes
        return (progress.frames >= cfg.train.total_frames
                or (minutes is not None and progress.elapsed >= 60 * minutes))

    if progress.imitation_epoch < imitation_epochs(cfg):
        imitate(cfg, net, optim, update, progress, items, directory, logger, checkpoint)
    keys, bc = LOSS_KEYS, None
    if cfg.train.bc_coeff > 0 and not out_of_budget():
        keys, bc = (*LOSS_KEYS, "loss_bc"), demo_buffer(cfg, directory)
        bc_loss = PlannerImitation(net, cfg.loss.gamma)

    def rl_step(batch: TensorDict) -> TensorDict:
        """One update of the A2C / PPO loss on ``batch`` (+ ``train.bc_coeff`` x the imitation
        NLL of a sampled batch of oracle demonstrations)."""
        losses = a2c(batch)
        if bc is not None:
            losses["loss_bc"] = cfg.train.bc_coeff * bc_loss(bc.sample())["loss_imitation"]
        return update(losses, keys, "entropy")
    collector = None
    if not out_of_budget():
        collector = make_collector(cfg.collector, env_factory(cfg.env, planner_cfg),
                                   a2c.collector_policy())
        collector.set_seed(cfg.seed + 7919 * progress.iteration)  # fresh maps after a resume
    try:
        t_start = time.perf_counter()
        base_elapsed = progress.elapsed
        t_collect = time.perf_counter()
        for data in (collector if collector is not None else ()):
            collect_time = time.perf_counter() - t_collect
            data = data.reshape(-1, data.shape[-1])  # multi-worker [W, N, T] -> [W * N, T]
            progress.iteration += 1
            progress.frames += data.numel()
            metrics = schedules()

            t0 = time.perf_counter()
            a2c.advantage(data)
            inputs = data.select(*a2c.update_keys, strict=False)  # not the stored next states
            losses = []
            if cfg.train.minibatches == 1:  # the whole batch; no permutation drawn
                losses = [rl_step(inputs) for _ in range(cfg.train.epochs)]
            else:  # every row once an epoch, minibatches of rows from a replay buffer
                rows = minibatch_buffer(inputs, cfg.train.minibatches,
                                        seed=cfg.seed * 1_000_003 + progress.iteration)
                losses = [rl_step(batch) for _ in range(cfg.train.epochs) for batch in rows]
            update_time = time.perf_counter() - t0
            if collector is not None and cfg.collector.kind != "single":
                collector.update_policy_weights_()

            progress.elapsed = base_elapsed + time.perf_counter() - t_start
            metrics |= {f"train/{k}": v.item() for k, v in torch.stack(losses).mean().items()}
            metrics |= episode_stats(data)
            metrics |= {
                "time/fps": data.numel() / (collect_time + update_time),
                "time/collect_fps": data.numel() / collect_time,
                "time/update_fps": data.numel() / update_time,
                "time/elapsed_min": progress.elapsed / 60,
                "train/iteration": progress.iteration,
            }
            if cfg.eval.interval and progress.iteration % cfg.eval.interval == 0:
                progress.last_eval = evaluate(net, items, cfg.eval.seed)
                metrics |= progress.last_eval
                show_executions(cfg, net, items, logger, progress.iteration // cfg.eval.interval,
                                progress.frames, "eval/exec")
            logger.log_metrics(metrics, step=progress.frames)
            print(_line(progress, metrics), flush=True)

            done = out_of_budget()
            if done or progress.iteration % cfg.run.checkpoint_interval == 0:
                checkpoint()
            if done:
                break
            t_collect = time.perf_counter()
    finally:
        if collector is not None:
            collector.shutdown()

    final = evaluate(net, items, cfg.eval.seed, random_baseline=True)
    logger.log_metrics(final, step=progress.frames)
    logger.close()
    progress.last_eval = final
    checkpoint()
    summary = {
        "iteration": progress.iteration,
        "frames": progress.frames,
        "training_time_s": round(progress.elapsed, 1),
        "fps": round(progress.frames / max(progress.elapsed, 1e-9), 1),
        "imitation_epochs": progress.imitation_epoch,
        "imitation_time_s": round(progress.imitation_elapsed, 1),
        "metrics": final,
        "oracle": "100% on every held-out set (items are kept only where the oracle succeeds)",
        "heldout_sets": {name: sum(it.cls == name for it in items)
                         for name in dict.fromkeys(it.cls for it in items)},
    }
    (directory / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if cfg.run.export:
        export(Path(cfg.run.export).expanduser().absolute(), net, cfg, summary)
    return summary


def recipe_differences(cfg: Config, stored: dict[str, Any]) -> list[str]:
    """The settings (``group.key``) in which ``cfg`` differs from the config ``stored`` beside
    an exported planner: all but ``threads``, the ``run`` and ``logger`` groups and where
    ``dagger.init``'s file lives (only whether there is one); keys added after that export
    count as defaults."""
    ours = OmegaConf.to_container(OmegaConf.structured(cfg))
    default = OmegaConf.to_container(OmegaConf.structured(Config()))
    differ = []
    for group, values in ours.items():
        if group in ("threads", "run", "logger"):
            continue
        theirs = stored.get(group, default[group])
        if not isinstance(values, dict):
            differ += [] if values == theirs else [group]
            continue
        for key, value in values.items():
            other = theirs.get(key, default[group][key])
            if (group, key) == ("dagger", "init"):
                value, other = bool(value), bool(other)
            differ += [] if value == other else [f"{group}.{key}"]
    return differ


def check_export(cfg: Config) -> None:
    """Refuse, before training, a ``run.export`` that would overwrite a planner exported with
    other settings (an experiment that forgot ``run.export=``); the same recipe may rewrite it.

    Raises:
        ConfigError: naming the path and the settings that differ.
    """
    if not cfg.run.export:
        return
    meta = Path(cfg.run.export).expanduser().with_suffix(".json")
    if not meta.is_file():
        return
    try:
        stored = json.loads(meta.read_text())["config"]
    except (json.JSONDecodeError, KeyError, TypeError):
        raise ConfigError(f"run.export={cfg.run.export}: {meta} is not an export's record "
                          "(no config in it): export elsewhere or delete both files") from None
    differ = recipe_differences(cfg, stored)
    if differ:
        raise ConfigError(
            f"run.export={cfg.run.export} holds a planner made with other settings "
            f"({', '.join(differ[:6])}{', ...' if len(differ) > 6 else ''}): export elsewhere "
            "(run.export=PATH, or run.export= for none) or delete that file first")


def export(path: Path, net: CompositionalPlanner, cfg: Config, summary: dict) -> None:
    """The released planner: a :func:`~ltl_torchrl.models.load_planner` file (written
    atomically) and ``path.with_suffix('.json')`` with the config, metrics and training time."""
    config = OmegaConf.to_container(OmegaConf.structured(cfg))
    save_checkpoint(path, {
        "kind": "planner_export",
        "planner_config": net.config.to_dict(),
        "state_dict": net.state_dict(),
        "config": config,
        "summary": summary,
    })
    path.with_suffix(".json").write_text(
        json.dumps({"config": config, **summary}, indent=2) + "\n"
    )


def _line(progress: Progress, m: dict[str, float]) -> str:
    def g(k, fmt="{:.3f}"):
        v = m.get(k)
        return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else fmt.format(v)

    text = (f"[planner] it {progress.iteration} frames {progress.frames} "
            f"success {g('train/success_rate')} len {g('train/episode_length', '{:.1f}')} "
            f"entropy {g('train/entropy')} critic {g('train/loss_critic', '{:.4f}')} "
            f"fps {g('time/fps', '{:.0f}')}")
    if "eval/all" in m:
        text += (f" | eval classes {g('eval/classes')} general {g('eval/general')}")
    return text
