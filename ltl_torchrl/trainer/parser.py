"""Parser stage: ``python -m ltl_torchrl.trainer --config-name parser [key=value ...]``.

``method`` picks the training step (one function each, the equation in its docstring):

- ``supervised`` — maximum likelihood on the true formulas, ``J = J_SUP + α J_GEN``
  (:class:`~ltl_torchrl.losses.SupervisedLoss`); model selection on validation
  (Exact, Exec) of greedy parses;
- ``seq2seq`` — the end-to-end language-to-action baseline (Appendix D), teacher-forced on
  the demonstrations; selection on validation Plan of greedy episodes;
- ``reinforce`` / ``iml`` — weak supervision from (command, demonstrations) pairs and the
  planner's reward, never a formula (``ltl_torchrl.trainer.weak``); selection on validation
  Exec of greedy parses.

Every epoch writes ``<run.root>/<run.name>/checkpoint.pt`` (atomic; a rerun of the same
command resumes from it, at epoch granularity) and, when validation improves, the best model
to ``run.export``. Scalars go to CSV (+ wandb offline / TensorBoard, ``logger.*``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
from tqdm.auto import tqdm

from ltl_torchrl.collectors import CollectorConfig
from ltl_torchrl.data import Command, load_commands
from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.maps import maps_to_layout
from ltl_torchrl.envs.parse_env import accepts_all
from ltl_torchrl.losses import SupervisedLoss
from ltl_torchrl.ltl import accepts, equivalent, ground
from ltl_torchrl.models import Parser, ParserConfig, WordVocab
from ltl_torchrl.models.seq2seq import Seq2SeqAgent, Seq2SeqConfig
from ltl_torchrl.trainer.checkpoint import load_checkpoint, save_checkpoint
from ltl_torchrl.trainer.common import (
    REPO_ROOT,
    ConfigError,
    repo_path,
    require_file,
    run_dir,
    save_config,
    setup,
)
from ltl_torchrl.trainer.loggers import LoggerConfig, Loggers, make_loggers, trim_csv_scalars
from ltl_torchrl.trainer.progress import epochs_left, plain_library_logs


@dataclass
class DataConfig:
    dir: str = "data/machine"  # {train,val}.jsonl (relative paths: from the repo root)


@dataclass
class OptimConfig:
    lr: float = 1e-3
    lr_decay: float = 1.0  # the learning rate of epoch e (0-based) is lr * lr_decay ** e
    batch_size: int = 32
    epochs: int = 40
    grad_clip: float = 5.0


@dataclass
class LossConfig:
    gen_coeff: float = 0.1  # α of J_GEN (0: no generator term)


@dataclass
class WeakConfig:
    """Weak supervision (``method=reinforce | iml``): exploration, reward, schedules."""

    planner: str = "checkpoints/planner.pt"  # the reward's planner (docs/spec.md §5)
    reward: str = "planner"  # the demonstrator model of R(z, E): planner (the paper's: the
    #                          learned planner's likelihood) | rational | maxent (exact models,
    #                          data/demonstrators.py) | accept (1 if every demo is accepted)
    demo_epsilon: float = 0.01  # rational / maxent: weight of off-model behaviour (ε)
    maxent_slack: int = 2  # maxent: steps beyond each demo's length in the episode count
    select: str = "exec"  # the exported epoch's validation criterion: exec (ties: reward) |
    #                       reward (the mean R of greedy parses; ties: exec)
    early_factor: float = 1.0  # R(z, E) * this when z accepts a demo before its end (an
    #                 episode would stop there, docs/spec.md §2.7); 1: §5.5, 0: such z earn 0
    size_decay: float = 1.0  # R(z, E) * size_decay ** (tokens of z): simplicity prior (1: off)
    samples: int = 16  # K formulas per command per batch (the paper's IML: 128)
    commands: int = 64  # B commands per collector batch
    epsilon: float = 0.15  # ε-dithering at epoch 0 ...
    epsilon_final: float = 0.15  # ... linearly to this at the last epoch
    budget_start: int = 5  # curriculum: formula length budget (tokens) at epoch 0,
    budget_step: int = 3  # + this ...
    budget_every: int = 2  # ... every this many epochs (the paper: 3 every 10), up to max_len
    gen_warmup: int = 0  # α of J_GEN grows linearly from 0 over this many epochs (0: constant)
    baseline: str = "mean"  # reinforce: mean (leave-one-out over the K samples) | learned
    memory: int = 4  # iml: pseudo-gold formulas kept per command
    weighting: str = "uniform"  # iml: uniform (β = 0) | reward | best | marginal (MML)
    fit_passes: int = 4  # iml: passes over the memory after each exploration round
    describe: float = 0.0  # iml: λ, rank the memory by log R + λ log p(x | z) (0: by R)
    memory_keep: int = 0  # iml: formulas ranked per command, the `memory` best trained (0: memory)
    edits: int = 0  # iml: neighbours of each best formula rewarded per epoch, ranked by the
    #                 reward's factors and the describer when on (0: off)
    mine: int = 0  # iml: mined formulas per command offered to the memory before the first
    #                fit (ltl/mining.py; 0: off)
    mine_terms: int = 3  # iml: most temporal terms in a mined formula (1..3)
    wraps: list[str] = field(default_factory=list)  # iml edits: unary operators that may
    #                 wrap a subformula (e.g. [F, G]; empty: the search never adds one)


@dataclass
class RunConfig:
    root: str = "runs"
    name: str = "parser-supervised"
    resume: bool = True
    max_minutes: float = 20.0  # stop after the epoch that crosses this budget (over restarts)
    export: str = "checkpoints/parser-supervised.pt"  # the released (best validation) model
    overwrite: bool = False  # true: the export may replace a released file in checkpoints/


@dataclass
class Config:
    method: str = "supervised"  # supervised | seq2seq | reinforce | iml
    seed: int = 0
    threads: int = 1
    data: DataConfig = field(default_factory=DataConfig)
    model: ParserConfig = field(default_factory=ParserConfig)
    seq2seq: Seq2SeqConfig = field(default_factory=Seq2SeqConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    weak: WeakConfig = field(default_factory=WeakConfig)
    collector: CollectorConfig = field(default_factory=CollectorConfig)
    run: RunConfig = field(default_factory=RunConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)


def load_splits(cfg: Config, need_formula: bool) -> tuple[list[Command], list[Command]]:
    """The train and validation commands of ``cfg.data.dir`` (``need_formula``: required)."""
    d = repo_path(cfg.data.dir)
    train, val = (load_commands(require_file(d / f"{s}.jsonl", f"{s} split"), need_formula)
                  for s in ("train", "val"))
    for name, split in (("train", train), ("val", val)):
        if not split:  # no validation: no epoch could be chosen to export
            raise ConfigError(f"{d / name}.jsonl has no commands")
    return train, val


class _Run:
    """Run directory, loggers, resume state and the time budget of one training run."""

    def __init__(self, cfg: Config):
        check_run(cfg.run)
        self.cfg, self.dir = cfg, run_dir(repo_path(cfg.run.root), cfg.run.name)
        export = repo_path(cfg.run.export)  # this run's (the lock is held): a killed write's
        for leftover in export.parent.glob(f".{export.name}.*.tmp"):  # temporary file goes
            leftover.unlink(missing_ok=True)
        save_config(cfg, self.dir)
        self.last = self.dir / "checkpoint.pt"
        self.logger = make_loggers(cfg.logger, self.dir, cfg.run.name)
        self.start = time.monotonic()
        self.resumed: dict | None = None
        if cfg.run.resume and self.last.is_file():
            state = load_checkpoint(self.last, kind=f"{cfg.method}-train")
            saved = state["train_config"]  # runs from before model.embeddings fine-tuned
            saved["model"] = {"embeddings": "finetune", **saved["model"]}
            if saved != _arch(cfg):
                raise ConfigError(f"{self.last} was made with another model/data config; "
                                  "use another run.name or run.resume=false")
            self.resumed = state
        self.before = float((self.resumed or {}).get("elapsed_s", 0.0))

    def elapsed(self) -> float:
        """Training seconds, summed over restarts (the ``run.max_minutes`` budget)."""
        return self.before + time.monotonic() - self.start

    def out_of_time(self) -> bool:
        return self.elapsed() > 60 * self.cfg.run.max_minutes

    def save(self, model, optim, epoch: int, best: tuple, history: list,
             state: dict | None = None) -> None:
        save_checkpoint(self.last, {
            "kind": f"{self.cfg.method}-train", "train_config": _arch(self.cfg),
            "model": model.payload(), "optim": optim.state_dict(), "epoch": epoch,
            "best": best, "history": history, "rng": torch.get_rng_state(), "state": state,
            "elapsed_s": self.elapsed(),
        })


def check_run(run: RunConfig) -> None:
    """Refuse, before anything is written, a time budget that trains nothing and an export
    that would replace a released file (``checkpoints/``) unless ``run.overwrite``."""
    if not run.max_minutes > 0:
        raise ConfigError(f"run.max_minutes must be > 0, got {run.max_minutes}")
    export = repo_path(run.export).resolve()
    released = (REPO_ROOT / "checkpoints").resolve()
    if export.is_file() and export.is_relative_to(released) and not run.overwrite:
        raise ConfigError(f"run.export={run.export} is a released file: export elsewhere "
                          f"(e.g. run.export=runs/{run.name}/parser.pt) or pass "
                          "run.overwrite=true to replace it")


def _arch(cfg: Config) -> dict:
    """What must match for a resume: model sizes, data, method, loss."""
    c = OmegaConf.to_container(OmegaConf.structured(cfg))
    return {k: c[k] for k in ("method", "data", "model", "seq2seq", "loss", "weak")}


def optimizer_step(optim: torch.optim.Optimizer, params, losses: TensorDict, clip: float
                   ) -> dict[str, float]:
    """One Adam step on the sum of the ``loss_*`` entries (gradient norm clipped); the
    detached scalars."""
    total = sum(v for k, v in losses.items() if k.startswith("loss_"))
    optim.zero_grad()
    total.backward()
    torch.nn.utils.clip_grad_norm_(params, clip)
    optim.step()
    return {k: float(v.detach()) for k, v in losses.items()}


def minibatch_epoch(rb: ReplayBuffer, steps: int, loss_fn: Callable, optim, params,
                    clip: float) -> dict[str, float]:
    """``steps`` minibatches from ``rb``, one step each; the mean of every scalar."""
    sums: dict[str, float] = {}
    for _ in range(steps):
        for k, v in optimizer_step(optim, params, loss_fn(rb.sample()), clip).items():
            sums[k] = sums.get(k, 0.0) + v / steps
    return sums


def fit_epochs(cfg: Config, model, train_epoch: Callable[[int, torch.optim.Optimizer], dict],
               validate: Callable[[], dict], key: Callable[[dict], tuple], state=None,
               params: list | None = None, show: Callable[[Loggers, int], object] | None = None
               ) -> dict:
    """The shared epoch loop: ``train_epoch(epoch, optim)``, validation, selection of the best
    epoch (exported to ``run.export``), logs and a resumable checkpoint every epoch.

    ``state`` (``state_dict``/``load_state_dict``) is extra resumable training state (the IML
    memory, a learned baseline); ``params`` default to the model's; ``show(logger, step)``
    logs media (rendered executions) every ``logger.video_interval`` epochs.
    """
    run = _Run(cfg)
    params = list(model.parameters()) if params is None else params
    optim = torch.optim.Adam(params, lr=cfg.optim.lr)
    epoch0, best, history = 0, None, []
    if run.resumed is not None:
        model.load_state_dict(run.resumed["model"]["state_dict"])
        optim.load_state_dict(run.resumed["optim"])
        torch.set_rng_state(run.resumed["rng"])
        if state is not None:
            state.load_state_dict(run.resumed["state"])
        epoch0, best, history = (run.resumed[k] for k in ("epoch", "best", "history"))
        trim_csv_scalars(run.dir, epoch0)  # rows of an epoch logged but never checkpointed
        print(f"resumed {run.last} at epoch {epoch0}")
    bar = tqdm(range(epoch0, cfg.optim.epochs), desc=cfg.run.name, unit="epoch",
               initial=epoch0, total=cfg.optim.epochs, disable=None)  # off without a TTY
    for epoch in bar:
        model.train()
        t0 = time.monotonic()
        for group in optim.param_groups:  # from the epoch alone, so a resumed run agrees
            group["lr"] = cfg.optim.lr * cfg.optim.lr_decay ** epoch
        sums = {**train_epoch(epoch, optim), "lr": optim.param_groups[0]["lr"]}
        model.eval()
        metrics = validate()
        score = key(metrics)
        improved = best is None or score > tuple(best)
        if improved:
            best = score
            save_checkpoint(repo_path(cfg.run.export),
                            model.payload(epoch=epoch + 1, val=metrics, method=cfg.method))
        row = {**{f"train/{k}": v for k, v in sums.items()},
               **{f"val/{k}": v for k, v in metrics.items()}, "time/epoch_s": time.monotonic() - t0,
               "time/train_min": run.elapsed() / 60}
        run.logger.log_metrics(row, step=epoch + 1)
        every = cfg.logger.video_interval
        if show is not None and every > 0 and (epoch + 1) % every == 0:
            show(run.logger, epoch + 1)
        history.append({"epoch": epoch + 1, **row})
        tqdm.write(f"epoch {epoch + 1:3d} " + " ".join(
            f"{k.split('/')[-1]}={v:.4g}" for k, v in row.items()) + (" *" if improved else ""))
        bar.set_postfix({f"val_{k}": round(v, 3) for k, v in metrics.items()})
        run.save(model, optim, epoch + 1, best, history,
                 state.state_dict() if state is not None else None)
        if run.out_of_time():
            tqdm.write(f"stopping: run.max_minutes={cfg.run.max_minutes} reached")
            break
        bar.total = epochs_left(epoch + 1, cfg.optim.epochs, run.elapsed(),
                                60 * cfg.run.max_minutes)  # the ETA under the time budget
        bar.refresh()
    bar.close()
    run.logger.close()
    return {"best": best, "history": history, "checkpoint": str(repo_path(cfg.run.export)),
            "run_dir": str(run.dir)}


def _dataset_epochs(cfg: Config, model, data: TensorDict, loss_fn: Callable):
    """``train_epoch`` for a fixed dataset: every row once per epoch, in minibatches.

    Each epoch gets a new buffer, so its order is drawn from the RNG state the checkpoint
    saves (a sampler kept across epochs holds the next order, drawn at the end of the last
    one, where a resumed run could not see it).
    """
    steps = math.ceil(len(data) / cfg.optim.batch_size)
    params = list(model.parameters())

    def epoch(_: int, optim) -> dict[str, float]:
        rb = ReplayBuffer(storage=LazyTensorStorage(len(data)),
                          sampler=SamplerWithoutReplacement(), batch_size=cfg.optim.batch_size)
        rb.extend(data)
        return minibatch_epoch(rb, steps, loss_fn, optim, params, cfg.optim.grad_clip)

    return epoch


# ---- supervised ------------------------------------------------------------------------


def formula_dataset(parser: Parser, commands: Sequence[Command], max_len: int) -> TensorDict:
    """``tokens [N, T]``, ``length [N]``, ``target [N, L]`` for commands with formulas."""
    tokens, length = parser.words.encode_batch([c.sentence for c in commands],
                                               parser.config.max_words)
    formulas = [c.parsed for c in commands]
    longest = max(f.size for f in formulas)
    if longest > max_len:
        raise ConfigError(f"a training formula has {longest} tokens > model.max_len={max_len}")
    target = torch.as_tensor(parser.formulas.encode_batch(formulas, max_len + 1))
    return TensorDict(tokens=tokens, length=length, target=target, batch_size=[len(commands)])


def trim_padding(batch: TensorDict, **keys: str) -> TensorDict:
    """Cut padding: ``tokens`` to the longest ``length``, each of ``keys`` to its last non-PAD."""
    out = batch.clone(False)
    out.set("tokens", batch["tokens"][:, : int(batch["length"].max())])
    for k in keys:  # [B, L] or [B, M, L]: cut the last dimension
        ids = batch[k]
        width = int((ids != 0).long().sum(-1).max()) if ids.numel() else 1
        out.set(k, ids[..., : max(width, 1)])
    return out


def parser_val_metrics(parser: Parser, commands: Sequence[Command], mode: str = "greedy",
                       rewards=None) -> dict[str, float]:
    """Exec (all demo traces accepted) of ``mode`` parses, Exact (semantic equivalence) when
    every command carries its formula, and the mean reward when ``rewards`` (a
    ``FormulaRewards`` over ``commands``) is given."""
    preds = parser.parse([c.sentence for c in commands], mode=mode)
    n = max(len(commands), 1)
    out = {"exec": sum(accepts_all(p, [d.trace for d in c.demos])
                       for p, c in zip(preds, commands, strict=True)) / n}
    if all(c.formula is not None for c in commands):
        out["exact"] = sum(equivalent(p, c.parsed)
                           for p, c in zip(preds, commands, strict=True)) / n
    if rewards is not None:
        out["reward"] = float(rewards(list(range(len(commands))), preds).sum()) / n
    return out


def train_supervised(cfg: Config) -> dict:
    """``J = -1/B Σ_b log p(z_b | x_b) + α · (-1/B Σ_b log p(x_b | x_b))`` (teacher forcing).

    Selection: the epoch with the best validation (Exact, Exec), greedy decoding.
    """
    train, val = load_splits(cfg, need_formula=True)
    parser = Parser(WordVocab.build(c.sentence for c in train), cfg.model)
    print(parser.init_embeddings())
    data = formula_dataset(parser, train, cfg.model.max_len)
    loss = SupervisedLoss(parser, cfg.loss.gen_coeff, max_len=cfg.model.max_len)
    print(f"parser: {sum(p.numel() for p in parser.parameters()):,} parameters, "
          f"{len(parser.words)} words, {len(train)} train / {len(val)} val commands")
    return fit_epochs(cfg, parser, _dataset_epochs(cfg, parser, data,
                                             lambda b: loss(trim_padding(b, target="target"))),
                lambda: parser_val_metrics(parser, val),
                lambda m: (m["exact"], m["exec"]))


# ---- seq2seq baseline ------------------------------------------------------------------


def demo_dataset(agent: Seq2SeqAgent, commands: Sequence[Command]) -> TensorDict:
    """One row per (command, demonstration): sentence ids, start map, padded actions."""
    rows = [(c, d) for c in commands for d in c.demos]
    tokens, length = agent.words.encode_batch([c.sentence for c, _ in rows],
                                              agent.config.max_words)
    grid, agent_pos, facing = maps_to_layout([d.map for _, d in rows])
    actions = W.pad_actions([d.actions for _, d in rows], W.HORIZON)
    n_actions = torch.tensor([len(d.actions) for _, d in rows])
    return TensorDict(tokens=tokens, length=length, grid=grid, agent=agent_pos, facing=facing,
                      actions=actions, n_actions=n_actions, batch_size=[len(rows)])


def seq2seq_plan(agent: Seq2SeqAgent, commands: Sequence[Command]) -> dict[str, float]:
    """Plan: fraction of (command, demo map) episodes whose greedy trace satisfies the
    grounded true formula."""
    rows = [(c, d) for c in commands for d in c.demos]
    out = agent.rollout([c.sentence for c, _ in rows], [d.map for _, d in rows])
    ok = [accepts(ground(c.parsed), tr) for (c, _), tr in zip(rows, out["traces"], strict=True)]
    return {"plan": sum(ok) / max(len(ok), 1)}


def train_seq2seq(cfg: Config) -> dict:
    """``J = -Σ_t log p(a_t | x, a_<t, o_≤t)`` over demo actions then ``stop`` (Appendix D).

    Selection: the epoch with the best validation Plan.
    """
    train, val = load_splits(cfg, need_formula=True)
    agent = Seq2SeqAgent(WordVocab.build(c.sentence for c in train), cfg.seq2seq)
    print(agent.init_embeddings())
    data = demo_dataset(agent, train)

    def loss(b: TensorDict) -> dict:
        b = trim_padding(b)
        h = int(b["n_actions"].max())
        return {"loss_nll": agent.nll(b["tokens"], b["length"],
                                      (b["grid"], b["agent"], b["facing"]),
                                      b["actions"][:, :h], b["n_actions"])}

    return fit_epochs(cfg, agent, _dataset_epochs(cfg, agent, data, loss),
                lambda: seq2seq_plan(agent, val),
                lambda m: (m["plan"],))


def train_weak(cfg: Config) -> dict:
    """``reinforce`` and ``iml``: weak supervision from demonstrations (``trainer.weak``)."""
    from ltl_torchrl.trainer.weak import train  # imports this module's helpers

    return train(cfg)


METHODS: dict[str, Callable[[Config], dict]] = {
    "supervised": train_supervised,
    "seq2seq": train_seq2seq,
    "reinforce": train_weak,
    "iml": train_weak,
}


def run(cfg: Config) -> dict:
    for key, value in (("threads", cfg.threads), ("optim.epochs", cfg.optim.epochs),
                       ("optim.batch_size", cfg.optim.batch_size)):
        if value < 1:
            raise ConfigError(f"{key} must be >= 1, got {value}")
    setup(cfg.seed, cfg.threads)
    plain_library_logs()
    if cfg.method not in METHODS:
        raise ConfigError(f"method={cfg.method!r} is not available; known: {', '.join(METHODS)}")
    if not 0 < cfg.optim.lr_decay <= 1:
        raise ConfigError(f"optim.lr_decay must be in (0, 1], got {cfg.optim.lr_decay}")
    if not cfg.run.export or repo_path(cfg.run.export).is_dir():
        raise ConfigError(f"run.export={cfg.run.export!r} must name a file: the parser with the "
                          "best validation Exec is written there every time it improves")
    return METHODS[cfg.method](cfg)


__all__ = ["METHODS", "Config", "demo_dataset", "formula_dataset", "parser_val_metrics", "run",
           "seq2seq_plan", "train_seq2seq", "train_supervised"]
