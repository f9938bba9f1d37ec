"""The imitation stages of planner pretraining (``train.planner.pretrain``): behaviour cloning of
cached oracle demonstrations (optionally relabelled by the window expert), then DAgger rounds
over the planner's own executions.

Batches come from TorchRL replay buffers: an imitation epoch is one iteration of a buffer of the
demonstrations and labelled executions (:func:`imitation_buffer`); a DAgger round's tasks are a
random permutation's first ``dagger.episodes`` demonstrations. Each is drawn from a generator
seeded by the epoch or the round, so that a resumed run draws the same.
"""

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
from torchrl.data.replay_buffers import Sampler, SamplerWithoutReplacement

from ltl_torchrl.data.product import TransitionCache
from ltl_torchrl.envs.formula_tensors import FORMULA_KEY
from ltl_torchrl.losses.imitation import IMITATION_KEYS, PlannerImitation, length_batches
from ltl_torchrl.ltl import parse
from ltl_torchrl.models.planner import CompositionalPlanner
from ltl_torchrl.models.planner_arch import PlannerConfig
from ltl_torchrl.models.planner_checkpoint import load_planner
from ltl_torchrl.train.checkpoint import load_checkpoint, save_checkpoint
from ltl_torchrl.train.common import ConfigError
from ltl_torchrl.train.planner.config import Config, imitation_epochs
from ltl_torchrl.train.planner.dagger import dagger_rows
from ltl_torchrl.train.planner.state import Progress, evaluate, show_executions
from ltl_torchrl.train.planner.utils import EvalItem, expert_labels, make_demos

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
    return _rows_buffer(oracle_demos(cfg, directory), cfg.imitation.batch_size)


def _rows_buffer(data: TensorDict, batch_size: int, sampler: Sampler | None = None,
                generator: torch.Generator | None = None) -> ReplayBuffer:
    """``data`` in a replay buffer of its size (``sampler=None``: torchrl's RandomSampler;
    ``generator=None``: torch's RNG), without the ``formula_text`` no loss reads (strings are
    slow to store: ~6 s per 20k rows)."""
    buffer = ReplayBuffer(storage=LazyTensorStorage(len(data)), sampler=sampler,
                          batch_size=batch_size, generator=generator)
    buffer.extend(data.exclude("formula_text"))
    return buffer


class LengthBatchSampler(Sampler):
    """Samples a replay buffer without replacement in epochs of
    :func:`~ltl_torchrl.losses.imitation.length_batches` (drawn from the buffer's generator):
    batches of rows of similar ``length``, so that padding each to its longest wastes little.
    ``length`` is that of the rows the buffer holds, in storage order; the buffer's iteration
    stops at the end of each epoch (``ran_out``)."""

    def __init__(self, length: Tensor):
        self.length = length
        self._batches: list[Tensor] = []
        self._ran_out = False

    def sample(self, storage, batch_size: int) -> tuple[Tensor, dict]:
        if len(storage) != len(self.length):
            raise RuntimeError(f"LengthBatchSampler: the buffer holds {len(storage)} rows, "
                               f"the lengths {len(self.length)}")
        if not self._batches:
            self._batches = length_batches(self.length, batch_size, self._rng)
        index = self._batches.pop(0)
        self._ran_out = not self._batches
        return index, {}

    @property
    def ran_out(self) -> bool:
        return self._ran_out

    @ran_out.setter
    def ran_out(self, value: bool) -> None:
        self._ran_out = value

    def _empty(self) -> None:
        self._batches, self._ran_out = [], False

    def state_dict(self) -> dict[str, Any]:
        return {"batches": list(self._batches), "ran_out": self._ran_out}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self._batches, self._ran_out = list(state_dict["batches"]), state_dict["ran_out"]

    def dumps(self, path) -> None:
        Path(path).mkdir(parents=True, exist_ok=True)
        torch.save(self.state_dict(), Path(path) / "length_batches.pt")

    def loads(self, path) -> None:
        self.load_state_dict(torch.load(Path(path) / "length_batches.pt"))


def minibatch_buffer(data: TensorDict, minibatches: int, seed: int) -> ReplayBuffer:
    """A collected RL batch's rows in a replay buffer that yields them ``minibatches`` at a
    time without replacement, in an order drawn from ``seed`` (so a resumed run draws the
    same one, and the collector's action sampling keeps torch's stream)."""
    return _rows_buffer(data, math.ceil(len(data) / minibatches),
                        SamplerWithoutReplacement(), torch.Generator().manual_seed(seed))


def imitation_buffer(data: TensorDict, batch_size: int) -> ReplayBuffer:
    """``data`` (demonstrations and labelled executions) in a replay buffer whose iteration is
    one imitation epoch: every row once, in batches of about ``batch_size`` rows of similar
    length (:class:`LengthBatchSampler`); stored by :func:`_rows_buffer`."""
    return _rows_buffer(data, batch_size, LengthBatchSampler(data["length"]))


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
    tasks = demos[torch.randperm(len(demos), generator=gen)[:cfg.dagger.episodes]]  # no repeats
    t0 = time.perf_counter()
    rows = dagger_rows(cfg, net, tasks, seed=cfg.seed + round_)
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
    buffer = None  # the rows of the epochs since the last round
    while progress.imitation_epoch < total:
        t0 = time.perf_counter()
        after = progress.imitation_epoch - cfg.imitation.epochs  # DAgger epochs done
        for group in optim.param_groups:
            group["lr"] = cfg.imitation.lr if after < 0 else cfg.dagger.lr
        if after >= 0 and after % cfg.dagger.epochs == 0:
            dagger = dagger_round(cfg, net, demos, dagger, after // cfg.dagger.epochs,
                                  dagger_path)
            buffer = None
        if buffer is None:
            data = demos if dagger is None else dagger.exclude("round")
            if dagger is not None and cfg.dagger.demos:
                data = torch.cat([demos, data])
            buffer = imitation_buffer(data, cfg.imitation.batch_size)
        buffer.set_rng(torch.Generator().manual_seed(cfg.seed + 31 * progress.imitation_epoch))
        losses = torch.stack([update(loss_fn(batch), IMITATION_KEYS, "accuracy",
                                     max_grad_norm=cfg.imitation.max_grad_norm)
                              for batch in buffer]).mean()
        progress.imitation_epoch += 1
        progress.imitation_elapsed += time.perf_counter() - t0
        metrics = {f"imitation/{k}": v.item() for k, v in losses.items()}
        metrics |= {k.replace("eval/", "imitation/eval_"): v
                    for k, v in evaluate(net, items, cfg.eval.seed).items()}
        metrics["imitation/elapsed_min"] = progress.imitation_elapsed / 60
        metrics["imitation/dagger_rows"] = float(0 if dagger is None else len(dagger))
        metrics["imitation/rows"] = float(len(buffer))  # rows this epoch trained on
        logger.log_metrics(metrics, step=progress.imitation_epoch)
        show_executions(cfg, net, items, logger, progress.imitation_epoch,
                        progress.imitation_epoch, "imitation/exec")
        print(f"[planner] imitation epoch {progress.imitation_epoch}/{total} "
              f"nll {metrics['imitation/loss_imitation']:.3f} "
              f"accuracy {metrics['imitation/accuracy']:.3f} | eval classes "
              f"{metrics.get('imitation/eval_classes', math.nan):.3f} general "
              f"{metrics.get('imitation/eval_general', math.nan):.3f}", flush=True)
        checkpoint()
