"""The imitation stages of planner pretraining (``trainer.planner``): behaviour cloning of
cached oracle demonstrations (optionally relabelled by the window expert), then DAgger rounds
over the planner's own executions."""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict
from torch import Tensor
from torchrl.data import LazyTensorStorage, ReplayBuffer

from ltl_torchrl.data.oracle import TransitionCache
from ltl_torchrl.envs.formula_tensors import FORMULA_KEY
from ltl_torchrl.losses.imitation import IMITATION_KEYS, PlannerImitation, length_batches
from ltl_torchrl.ltl import parse
from ltl_torchrl.models.planner import CompositionalPlanner, PlannerConfig, load_planner
from ltl_torchrl.trainer.checkpoint import load_checkpoint, save_checkpoint
from ltl_torchrl.trainer.common import ConfigError
from ltl_torchrl.trainer.planner_config import Config, imitation_epochs
from ltl_torchrl.trainer.planner_state import Progress, evaluate, show_executions
from ltl_torchrl.trainer.planner_utils import EvalItem, dagger_rows, expert_labels, make_demos

DEMOS_FORMAT = 2  # demos.pt layout: 2 = with the optimal/distance labels and formula_text


def oracle_key(cfg: Config) -> dict[str, Any]:
    """The settings that define the oracle demonstrations (their cache key)."""
    return {"demos": cfg.imitation.demos, "seed": cfg.seed, "env": dataclasses.asdict(cfg.env),
            "format": DEMOS_FORMAT}


def oracle_demos(cfg: Config, directory: Path) -> TensorDict:
    """The ``imitation.demos`` demonstrations, cached in ``directory/demos.pt`` (made again when
    the settings that define them change)."""
    key = oracle_key(cfg)
    path = directory / "demos.pt"
    if path.is_file():
        cached = load_checkpoint(path, kind="planner_demos")
        if cached["key"] == key:
            return cached["demos"]
    t0 = time.perf_counter()
    demos = make_demos(cfg.env, cfg.imitation.demos, seed=cfg.seed + 104_729, progress=True)
    seconds = round(time.perf_counter() - t0, 1)
    print(f"[planner] {cfg.imitation.demos} oracle demonstrations in {seconds} s", flush=True)
    save_checkpoint(path, {"kind": "planner_demos", "key": key, "demos": demos,
                           "seconds": seconds})
    return demos


def demo_buffer(cfg: Config, directory: Path) -> ReplayBuffer:
    """The oracle demonstrations (``oracle_demos``) in a replay buffer that samples
    ``imitation.batch_size`` of them at a time (the RL stage's behaviour-cloning term); the
    sampling draws from torch's RNG, which a checkpoint restores."""
    demos = oracle_demos(cfg, directory)
    buffer = ReplayBuffer(storage=LazyTensorStorage(len(demos)),
                          batch_size=cfg.imitation.batch_size)
    buffer.extend(demos)
    return buffer


def relabelled_demos(cfg: Config, demos: TensorDict, directory: Path,
                     chunk: int = 2048) -> TensorDict:
    """``demos`` with the labels of ``dagger.expert`` along the same trajectories
    (``imitation.labels=expert``): where the oracle walked to an object the window had not
    shown, the window expert labels the moves that search for it. Cached chunk by chunk in
    ``directory/relabelled.pt``, so an interrupted run resumes the labelling."""
    d = cfg.dagger
    key = {"demos": oracle_key(cfg), "expert": d.expert, "samples": d.samples,
           "position": d.position, "chunk": chunk}
    path = directory / "relabelled.pt"
    parts: list[TensorDict] = []
    if path.is_file():
        cached = load_checkpoint(path, kind="planner_relabelled")
        parts = cached["parts"] if cached["key"] == key else []
    cache = TransitionCache()
    t0 = time.perf_counter()
    for lo in range(len(parts) * chunk, len(demos), chunk):
        rows = demos[lo: lo + chunk]
        formulas = [parse(f) for f in rows["formula_text"]]
        optimal, distance = expert_labels(rows, formulas, d.expert, d.samples,
                                          cfg.seed + 7919 + lo, cache, cfg.env.horizon,
                                          d.position)
        parts.append(TensorDict({"optimal": optimal, "distance": distance}, [len(rows)]))
        save_checkpoint(path, {"kind": "planner_relabelled", "key": key, "parts": parts})
        print(f"[planner] relabelled {lo + len(rows)}/{len(demos)} demonstrations "
              f"({d.expert}) in {time.perf_counter() - t0:.0f} s", flush=True)
    out = demos.clone()
    out.update(torch.cat(parts))
    return out


def initial_weights(init: str, planner_cfg: PlannerConfig) -> dict[str, Tensor]:
    """The weights of the planner file ``model.init``, which must have this run's architecture
    (fine-tuning a released planner, e.g. with more DAgger rounds)."""
    path = Path(init).expanduser()
    if not path.is_file():
        raise ConfigError(f"model.init={init}: no such file (a planner file, a run's run.export)")
    try:
        return load_planner(path, expected=planner_cfg).state_dict()
    except (ValueError, RuntimeError) as err:
        raise ConfigError(f"model.init={init}: {err} (set model.* to its sizes)") from None


def initial_rows(cfg: Config, demos: TensorDict) -> TensorDict | None:
    """The labelled executions of ``dagger.init`` (another run's ``dagger.pt``), as round -1:
    behaviour cloning trains on them beside the demonstrations and no round drops them."""
    if not cfg.dagger.init:
        return None
    path = Path(cfg.dagger.init).expanduser()
    if not path.is_file():
        raise ConfigError(f"dagger.init={cfg.dagger.init}: no such file (a run's dagger.pt)")
    rows = load_checkpoint(path, kind="planner_dagger")["rows"]
    for key, setting in (((FORMULA_KEY, "op"), "env.max_nodes"), ("action", "env.horizon")):
        mine, theirs = list(demos[key].shape[1:]), list(rows[key].shape[1:])
        if mine != theirs:
            raise ConfigError(f"dagger.init={cfg.dagger.init}: its rows have {key} of shape "
                              f"{theirs}, this run's {mine} ({setting} differs)")
    rows["round"] = torch.full((len(rows),), -1, dtype=torch.int64)
    return rows


def dagger_round(cfg: Config, net: CompositionalPlanner, demos: TensorDict,
                 done: TensorDict | None, round_: int, path: Path) -> TensorDict:
    """``done`` (the labelled executions of earlier rounds) plus those of round ``round_``,
    saved to ``path`` (rows of later rounds, left by an interrupted run, are dropped first)."""
    gen = torch.Generator().manual_seed(cfg.seed + 6007 * (round_ + 1))
    tasks = demos[torch.randperm(len(demos), generator=gen)[: cfg.dagger.episodes]]
    t0 = time.perf_counter()
    rows = dagger_rows(net, tasks, cfg.dagger.greedy, seed=cfg.seed + round_,
                       horizon=cfg.env.horizon, expert=cfg.dagger.expert,
                       samples=cfg.dagger.samples, position=cfg.dagger.position)
    rows["round"] = torch.full((len(rows),), round_, dtype=torch.int64)
    labelled = int((rows["distance"] > 0).sum())
    print(f"[planner] DAgger round {round_ + 1}/{cfg.dagger.rounds}: {len(rows)} executions, "
          f"{labelled} labelled states in {time.perf_counter() - t0:.0f} s", flush=True)
    if done is not None:
        rows = torch.cat([done[done["round"] < round_], rows])
    save_checkpoint(path, {"kind": "planner_dagger", "rows": rows})
    return rows


def imitate(cfg: Config, net: CompositionalPlanner, optim, update, progress: Progress,
            items: list[EvalItem], directory: Path, logger, checkpoint) -> None:
    """Imitation epochs until ``imitation.epochs`` of behaviour cloning and ``dagger.rounds`` x
    ``dagger.epochs`` of DAgger are done (each logged under ``imitation/``, evaluated on the
    held-out sets and checkpointed)."""
    demos = oracle_demos(cfg, directory)
    if cfg.imitation.labels == "expert":
        demos = relabelled_demos(cfg, demos, directory)
    loss_fn = PlannerImitation(net, cfg.loss.gamma, cfg.imitation.critic_coeff)
    total = imitation_epochs(cfg)
    dagger_path = directory / "dagger.pt"
    if progress.imitation_epoch > cfg.imitation.epochs and dagger_path.is_file():
        dagger = load_checkpoint(dagger_path, kind="planner_dagger")["rows"]  # init rows included
    else:
        dagger = initial_rows(cfg, demos)  # the labelled executions so far (None: none yet)
    while progress.imitation_epoch < total:
        t0 = time.perf_counter()
        after = progress.imitation_epoch - cfg.imitation.epochs  # DAgger epochs done
        for group in optim.param_groups:
            group["lr"] = cfg.imitation.lr if after < 0 else cfg.dagger.lr
        if after >= 0 and after % cfg.dagger.epochs == 0:
            dagger = dagger_round(cfg, net, demos, dagger, after // cfg.dagger.epochs,
                                  dagger_path)
        if dagger is None:
            data = demos
        else:
            data = dagger.exclude("round")
            data = torch.cat([demos, data]) if cfg.dagger.demos else data
        gen = torch.Generator().manual_seed(cfg.seed + 31 * progress.imitation_epoch)
        batches = length_batches(data["length"], cfg.imitation.batch_size, gen)
        losses = torch.stack([update(loss_fn(data[rows]), IMITATION_KEYS, "accuracy",
                                     max_grad_norm=cfg.imitation.max_grad_norm)
                              for rows in batches]).mean()
        progress.imitation_epoch += 1
        progress.imitation_elapsed += time.perf_counter() - t0
        metrics = {f"imitation/{k}": v.item() for k, v in losses.items()}
        metrics |= {k.replace("eval/", "imitation/eval_"): v
                    for k, v in evaluate(net, items, cfg.eval.seed).items()}
        metrics["imitation/elapsed_min"] = progress.imitation_elapsed / 60
        metrics["imitation/dagger_rows"] = float(0 if dagger is None else len(dagger))
        metrics["imitation/rows"] = float(len(data))  # rows this epoch trained on
        logger.log_metrics(metrics, step=progress.imitation_epoch)
        show_executions(cfg, net, items, logger, progress.imitation_epoch,
                        progress.imitation_epoch, "imitation/exec")
        print(f"[planner] imitation epoch {progress.imitation_epoch}/{total} "
              f"nll {metrics['imitation/loss_imitation']:.3f} "
              f"accuracy {metrics['imitation/accuracy']:.3f} | eval classes "
              f"{metrics.get('imitation/eval_classes', math.nan):.3f} general "
              f"{metrics.get('imitation/eval_general', math.nan):.3f}", flush=True)
        checkpoint()
