"""Pretrain the compositional planner: imitation of the oracle, then A2C/PPO (docs/spec.md §4).

    python -m ltl_torchrl.trainer --config-name planner [key=value ...]

The loop, in TorchRL's sota-implementations style (factories in :mod:`.planner_utils`, the
losses in :mod:`ltl_torchrl.losses.a2c` and :mod:`ltl_torchrl.losses.imitation`)::

    for epoch in imitation.epochs:              # behaviour cloning (0 epochs: RL only)
        for batch in length_batches(demos):     # oracle demonstrations, similar lengths
                                                #   (imitation.labels=expert: relabelled)
            update(PlannerImitation(batch))     # teacher-forced NLL + critic regression
    for round in dagger.rounds:                 # DAgger: the planner executes, the oracle
        data += dagger_rows(net, demos[subset]) #   labels every state it visits, and
        dagger.epochs x the epoch above on data #   imitation goes on over the aggregate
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
import random
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict, TensorDictBase
from torch import Tensor

from ltl_torchrl.collectors.factory import CollectorConfig, make_collector
from ltl_torchrl.data.oracle import TransitionCache
from ltl_torchrl.envs.formula_tensors import FORMULA_KEY
from ltl_torchrl.envs.maps import Map
from ltl_torchrl.losses.a2c import LOSS_KEYS, A2CConfig, PlannerA2C
from ltl_torchrl.losses.imitation import IMITATION_KEYS, PlannerImitation, length_batches
from ltl_torchrl.ltl import parse
from ltl_torchrl.models.planner import CompositionalPlanner, PlannerConfig, load_planner
from ltl_torchrl.trainer.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from ltl_torchrl.trainer.common import ConfigError, run_dir, save_config, setup
from ltl_torchrl.trainer.loggers import LoggerConfig, log_executions, make_loggers
from ltl_torchrl.trainer.planner_utils import (
    EnvConfig,
    EvalItem,
    dagger_rows,
    env_factory,
    expert_labels,
    make_actor_critic,
    make_demos,
    make_heldout_sets,
    run_episodes,
    success_table,
    uniform_policy,
    write_items,
)

CHECKPOINT_KIND = "planner"
DEMOS_FORMAT = 2  # demos.pt layout: 2 = with the optimal/distance labels and formula_text


# ------------------------------------------------------------------------------ config
@dataclass
class ModelConfig:
    """The ``model`` group: the planner's sizes (docs/spec.md §4.1 defaults: 64 / 64 / 32; memory
    off)."""

    obs_hidden: int = 64
    rnn_hidden: int = 64
    out_state: int = 32
    detach_state: bool = False
    memory_hidden: int = 0
    init: str = ""  # a planner file (another run's run.export) whose weights start this run

    def planner(self) -> PlannerConfig:
        return PlannerConfig(obs_hidden=self.obs_hidden, rnn_hidden=self.rnn_hidden,
                             out_state=self.out_state, detach_state=self.detach_state,
                             memory_hidden=self.memory_hidden)


@dataclass
class OptimConfig:
    """The ``optim`` group (released: RMSprop, lr 1e-3, gradient norm clipped at 0.5)."""

    name: str = "rmsprop"  # "rmsprop" or "adam"
    lr: float = 1e-3
    alpha: float = 0.99  # RMSprop smoothing constant
    eps: float = 1e-5
    max_grad_norm: float = 0.5
    anneal_lr: bool = False  # linear decay to 0 over train.total_frames


@dataclass
class TrainConfig:
    """The ``train`` group: budget and schedules."""

    total_frames: int = 2_000_000
    max_minutes: float | None = None  # training wall-clock budget, summed over restarts
    minibatches: int = 1  # updates per batch, on disjoint sets of rows
    epochs: int = 1  # passes over each batch (a new row split each); > 1 wants loss.kind=ppo
    entropy_coeff_final: float | None = None  # linear anneal of loss.entropy_coeff to this


@dataclass
class ImitationConfig:
    """The ``imitation`` group: behaviour cloning of oracle demonstrations before A2C/PPO
    (:mod:`ltl_torchrl.losses.imitation`; beyond the paper, ``epochs=0`` turns it off)."""

    epochs: int = 0  # passes over the demonstrations (0: none, as the released code)
    demos: int = 20000  # oracle demonstrations of training formulas, cached in the run dir
    batch_size: int = 256  # demonstrations per Adam step (of similar length)
    lr: float = 1.0e-3  # learning rate of these steps (then optim.lr for A2C/PPO)
    max_grad_norm: float = 5.0  # gradient clipping of these steps
    critic_coeff: float = 0.5  # weight of the critic's regression on the demo returns
    labels: str = "demo"  # demo: the oracle's actions | expert: relabelled by dagger.expert


@dataclass
class DaggerConfig:
    """The ``dagger`` group: rounds of DAgger after behaviour cloning (the planner executes
    demonstration tasks, the oracle labels every state it visits, with every tied action, and
    imitation continues over the demonstrations and all labelled executions so far)."""

    rounds: int = 0  # 0: behaviour cloning only
    episodes: int = 20000  # executions per round, of tasks drawn from the demonstrations
    epochs: int = 1  # imitation epochs over the aggregate after each round
    greedy: bool = False  # execute greedily (else sample from the planner)
    lr: float = 3.0e-4  # learning rate of these epochs (behaviour cloning: imitation.lr)
    expert: str = "oracle"  # labels: oracle (sees the map) or belief (sees what was seen)
    samples: int = 8  # belief: consistent maps per labelled state
    position: bool = False  # belief: the expert also knows where the robot stands
    demos: bool = True  # keep the behaviour-cloning demonstrations in the aggregate
    init: str = ""  # another run's dagger.pt: its labelled executions start the aggregate


@dataclass
class EvalConfig:
    """The ``eval`` group: held-out sets (``planner_utils``) and how often to evaluate."""

    interval: int = 25  # iterations between greedy evaluations (0: only at the end)
    per_class: int = 100  # items per class set
    general: int = 200  # items of general formulas
    seed: int = 2020  # seed of the held-out sets (formulas and maps)


@dataclass
class RunConfig:
    """The ``run`` group: where the run lives and what it leaves."""

    root: str = "runs"
    name: str = "planner"
    checkpoint_interval: int = 10  # iterations between checkpoints
    resume: bool = True  # continue from runs/<name>/checkpoint.pt when it exists
    export: str = ""  # path of the released planner file (and its .json); "" = none


@dataclass
class Config:
    """The schema of ``configs/planner.yaml``."""

    seed: int = 0
    threads: int = 1
    env: EnvConfig = field(default_factory=EnvConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    collector: CollectorConfig = field(default_factory=CollectorConfig)
    loss: A2CConfig = field(default_factory=A2CConfig)
    imitation: ImitationConfig = field(default_factory=ImitationConfig)
    dagger: DaggerConfig = field(default_factory=DaggerConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    run: RunConfig = field(default_factory=RunConfig)


def check_config(cfg: Config) -> None:
    workers = 1 if cfg.collector.kind == "single" else cfg.collector.num_workers
    rows = cfg.env.n_envs * workers
    if cfg.collector.frames_per_batch % rows:
        raise ConfigError(
            f"collector.frames_per_batch={cfg.collector.frames_per_batch} must be a multiple of "
            f"env.n_envs x workers = {rows} (every row collects the same number of steps)"
        )
    if cfg.collector.kind == "multiasync":
        raise ConfigError("collector.kind=multiasync gives stale batches; A2C is on-policy: "
                          "use single or multisync")
    if (cfg.loss.kind == "ppo" and cfg.collector.kind == "distributed"
            and cfg.collector.launcher != "mp"):
        raise ConfigError("loss.kind=ppo needs the collected action_log_prob, which remote "
                          f"workers (collector.launcher={cfg.collector.launcher}) do not return "
                          "with torchrl 0.14.1: use loss.kind=a2c train.epochs=1")
    if cfg.optim.name not in ("rmsprop", "adam"):
        raise ConfigError(f"optim.name must be 'rmsprop' or 'adam', got {cfg.optim.name!r}")
    if not 1 <= cfg.train.minibatches <= rows:
        raise ConfigError(f"train.minibatches must be in [1, {rows}]")
    if cfg.train.epochs < 1:
        raise ConfigError("train.epochs must be >= 1")
    if cfg.imitation.epochs < 0 or imitation_epochs(cfg) and (
            cfg.imitation.demos < 1 or cfg.imitation.batch_size < 1):
        raise ConfigError("imitation.epochs must be >= 0, and with imitation (epochs or "
                          "dagger.rounds > 0) imitation.demos and imitation.batch_size must be "
                          ">= 1")
    if cfg.dagger.rounds < 0 or cfg.dagger.rounds and (
            cfg.dagger.episodes < 1 or cfg.dagger.epochs < 1):
        raise ConfigError("dagger.rounds must be >= 0, and with rounds > 0 dagger.episodes and "
                          "dagger.epochs must be >= 1")
    if cfg.imitation.labels not in ("demo", "expert"):
        raise ConfigError(f"imitation.labels must be demo or expert, got "
                          f"{cfg.imitation.labels!r}")
    if cfg.dagger.expert not in ("oracle", "belief") or cfg.dagger.samples < 1:
        raise ConfigError(f"dagger.expert must be oracle or belief (got {cfg.dagger.expert!r}) "
                          f"and dagger.samples >= 1 (got {cfg.dagger.samples})")
    if cfg.loss.kind not in ("a2c", "ppo"):
        raise ConfigError(f"loss.kind must be 'a2c' or 'ppo', got {cfg.loss.kind!r}")
    if cfg.model.memory_hidden < 0:
        raise ConfigError(f"model.memory_hidden must be >= 0 (0: no memory input), got "
                          f"{cfg.model.memory_hidden}")


def imitation_epochs(cfg: Config) -> int:
    """Imitation epochs in all: behaviour cloning, then ``dagger.epochs`` per DAgger round."""
    return cfg.imitation.epochs + cfg.dagger.rounds * cfg.dagger.epochs


def make_optimizer(cfg: OptimConfig, params) -> torch.optim.Optimizer:
    """Adam or RMSprop with the ``foreach`` (multi-tensor) implementation: the same updates,
    bit for bit, as the single-tensor loop PyTorch uses by default on CPU, in fewer ops."""
    if cfg.name == "adam":
        return torch.optim.Adam(params, lr=cfg.lr, eps=cfg.eps, foreach=True)
    return torch.optim.RMSprop(params, lr=cfg.lr, alpha=cfg.alpha, eps=cfg.eps, foreach=True)


# ------------------------------------------------------------------------------ state
@dataclass
class Progress:
    """What a checkpoint restores besides weights and optimizer."""

    iteration: int = 0
    frames: int = 0
    elapsed: float = 0.0  # seconds of training, summed over restarts
    imitation_epoch: int = 0  # imitation epochs done (behaviour cloning, then DAgger)
    imitation_elapsed: float = 0.0  # their seconds, summed over restarts
    last_eval: dict[str, float] = field(default_factory=dict)


def rng_state() -> dict[str, Any]:
    np_state = np.random.get_state()
    return {
        "python": random.getstate(),
        "numpy": [np_state[0], np_state[1].tolist(), *np_state[2:]],
        "torch": torch.get_rng_state(),
    }


def set_rng_state(state: dict[str, Any]) -> None:
    random.setstate(_tuples(state["python"]))
    name, keys, *rest = state["numpy"]
    np.random.set_state((name, np.asarray(keys, dtype=np.uint32), *rest))
    torch.set_rng_state(state["torch"])


def _tuples(x):
    return tuple(_tuples(v) for v in x) if isinstance(x, list | tuple) else x


def save_state(path: Path, net: CompositionalPlanner, optim, progress: Progress,
               cfg: Config) -> None:
    save_checkpoint(path, {
        "kind": CHECKPOINT_KIND,
        "planner_config": net.config.to_dict(),
        "state_dict": net.state_dict(),
        "optimizer": optim.state_dict(),
        "progress": dataclasses.asdict(progress),
        "rng": rng_state(),
        "config": OmegaConf.to_container(OmegaConf.structured(cfg)),
    })


def load_state(path: Path, net: CompositionalPlanner, optim) -> Progress:
    """Restore a training checkpoint into ``net`` and ``optim``.

    Raises:
        CheckpointError: not a planner checkpoint, or one of another architecture.
    """
    ckpt = load_checkpoint(path, kind=CHECKPOINT_KIND)
    try:
        net.load_state_dict(ckpt["state_dict"])
    except (ValueError, RuntimeError) as err:
        raise CheckpointError(
            f"cannot resume from {path}: {err}. Delete it, pass run.resume=false, or choose "
            "another run.name"
        ) from None
    optim.load_state_dict(ckpt["optimizer"])
    set_rng_state(ckpt["rng"])
    return Progress(**ckpt["progress"])


# ------------------------------------------------------------------------------ statistics
def episode_stats(data: TensorDictBase) -> dict[str, float]:
    """Statistics of the episodes that ended in ``data`` (and the mean reward per frame)."""
    nxt = data["next"]
    done = nxt["done"].squeeze(-1)
    out = {"train/reward": nxt["reward"].mean().item(), "train/episodes": float(done.sum())}
    if "task_reward" in nxt.keys():
        out["train/task_reward"] = nxt["task_reward"].mean().item()
    if done.any():
        task = nxt.get("task_reward", None)  # the unshaped reward when shaping is on
        final = (nxt["reward"] if task is None else task).squeeze(-1)[done]
        out["train/success_rate"] = (final > 0).float().mean().item()
        out["train/episode_length"] = nxt["world", "steps"][done].float().mean().item()
    return out


def evaluate(net: CompositionalPlanner, items: list[EvalItem], seed: int,
             random_baseline: bool = False) -> dict[str, float]:
    """Greedy success of ``net`` per held-out set (``eval/<set>``), and of the uniform random
    policy (``random/<set>``) if asked."""
    if not items:
        return {}
    success, lengths = run_episodes(net, items, greedy=True)
    metrics = {f"eval/{k}": v for k, v in success_table(items, success).items()}
    metrics["eval/episode_length"] = float(np.mean(lengths))
    if random_baseline:
        ok, _ = run_episodes(uniform_policy(net.config), items, greedy=False, seed=seed)
        metrics |= {f"random/{k}": v for k, v in success_table(items, ok).items()}
    return metrics


def heldout_items(cfg: Config, directory: Path) -> list[EvalItem]:
    """The held-out sets, cached in ``directory/heldout.jsonl`` (rebuilt when the eval or env
    settings that define them change)."""
    key = {"eval": dataclasses.asdict(cfg.eval) | {"interval": None},
           "heldout_fraction": cfg.env.heldout_fraction, "max_nodes": cfg.env.max_nodes,
           "class_max_size": cfg.env.class_max_size,
           "general_max_size": cfg.env.general_max_size, "horizon": cfg.env.horizon}
    path, meta = directory / "heldout.jsonl", directory / "heldout.meta.json"
    if path.is_file() and meta.is_file() and json.loads(meta.read_text()) == key:
        items = []
        for line in path.read_text().splitlines():
            d = json.loads(line)
            demo = d["demos"][0]
            items.append(EvalItem(d["formula"], d["class"], Map.from_json(demo["map"]),
                                  tuple(demo.get("actions", ()))))
        return items
    if cfg.eval.per_class <= 0 and cfg.eval.general <= 0:
        return []
    items = make_heldout_sets(cfg.env, cfg.eval.per_class, cfg.eval.general, cfg.eval.seed)
    write_items(path, items)
    meta.write_text(json.dumps(key))
    return items


def show_executions(cfg: Config, net: CompositionalPlanner, items: list[EvalItem], logger,
                    count: int, step: int, tag: str) -> None:
    """Rendered greedy executions of the first two held-out items, every
    ``logger.video_interval``-th evaluation (``count`` evaluations so far)."""
    every = cfg.logger.video_interval
    if items and every > 0 and count % every == 0:
        shown = items[:2]
        log_executions(logger, net, [it.formula for it in shown], [it.map for it in shown],
                       step, tag=tag)


# ------------------------------------------------------------------------------ imitation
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


# ------------------------------------------------------------------------------ the loop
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
            for _ in range(cfg.train.epochs):
                if cfg.train.minibatches == 1:
                    losses.append(update(a2c(inputs), LOSS_KEYS, "entropy"))
                else:
                    rows = torch.randperm(data.shape[0]).chunk(cfg.train.minibatches)
                    losses += [update(a2c(inputs[r]), LOSS_KEYS, "entropy") for r in rows]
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
