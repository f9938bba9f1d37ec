"""Parser stage: ``python -m ltl_torchrl.trainer --config-name parser [key=value ...]``.

``method`` picks the training step (one function each, the equation in its docstring):

- ``supervised`` — maximum likelihood on the true formulas, ``J = J_SUP + α J_GEN``
  (:class:`~ltl_torchrl.losses.SupervisedLoss`); model selection on validation
  (Exact, Exec) of greedy parses;
- ``seq2seq`` — the end-to-end language-to-action baseline (Appendix D), teacher-forced on
  the demonstrations; selection on validation Plan of greedy episodes;
- ``reinforce`` / ``iml`` — weak supervision, added to :data:`METHODS` by the next step.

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

from ltl_torchrl.data import Command, load_commands
from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.maps import maps_to_layout
from ltl_torchrl.envs.parse_env import accepts_all
from ltl_torchrl.losses import SupervisedLoss
from ltl_torchrl.ltl import accepts, equivalent, ground
from ltl_torchrl.ltl.symbols import ACTIONS
from ltl_torchrl.models import Parser, ParserConfig, WordVocab
from ltl_torchrl.models.seq2seq import Seq2SeqAgent, Seq2SeqConfig
from ltl_torchrl.trainer.checkpoint import load_checkpoint, save_checkpoint
from ltl_torchrl.trainer.common import (
    ConfigError,
    repo_path,
    require_file,
    run_dir,
    save_config,
    setup,
)
from ltl_torchrl.trainer.loggers import LoggerConfig, make_loggers


@dataclass
class DataConfig:
    dir: str = "data/machine"  # {train,val}.jsonl (relative paths: from the repo root)


@dataclass
class OptimConfig:
    lr: float = 1e-3
    batch_size: int = 32
    epochs: int = 40
    grad_clip: float = 5.0


@dataclass
class LossConfig:
    gen_coeff: float = 0.1  # α of J_GEN (0: no generator term)


@dataclass
class RunConfig:
    root: str = "runs"
    name: str = "parser-supervised"
    resume: bool = True
    max_minutes: float = 20.0  # stop after the epoch that crosses this budget
    export: str = "checkpoints/parser-supervised.pt"  # the released (best validation) model


@dataclass
class Config:
    method: str = "supervised"  # supervised | seq2seq (reinforce | iml: next step)
    seed: int = 0
    threads: int = 1
    data: DataConfig = field(default_factory=DataConfig)
    model: ParserConfig = field(default_factory=ParserConfig)
    seq2seq: Seq2SeqConfig = field(default_factory=Seq2SeqConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    run: RunConfig = field(default_factory=RunConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)


def _splits(cfg: Config, need_formula: bool) -> tuple[list[Command], list[Command]]:
    d = repo_path(cfg.data.dir)
    train, val = (load_commands(require_file(d / f"{s}.jsonl", f"{s} split"), need_formula)
                  for s in ("train", "val"))
    return train, val


class _Run:
    """Run directory, loggers, resume state and the time budget of one training run."""

    def __init__(self, cfg: Config):
        self.cfg, self.dir = cfg, run_dir(repo_path(cfg.run.root), cfg.run.name)
        save_config(cfg, self.dir)
        self.last = self.dir / "checkpoint.pt"
        self.logger = make_loggers(cfg.logger, self.dir, cfg.run.name)
        self.start = time.monotonic()
        self.resumed: dict | None = None
        if cfg.run.resume and self.last.is_file():
            state = load_checkpoint(self.last, kind=f"{cfg.method}-train")
            if state["train_config"] != _arch(cfg):
                raise ConfigError(f"{self.last} was made with another model/data config; "
                                  "use another run.name or run.resume=false")
            self.resumed = state

    def out_of_time(self) -> bool:
        return time.monotonic() - self.start > 60 * self.cfg.run.max_minutes

    def save(self, model, optim, epoch: int, best: tuple, history: list) -> None:
        save_checkpoint(self.last, {
            "kind": f"{self.cfg.method}-train", "train_config": _arch(self.cfg),
            "model": model.payload(), "optim": optim.state_dict(), "epoch": epoch,
            "best": best, "history": history, "rng": torch.get_rng_state(),
        })


def _arch(cfg: Config) -> dict:
    """What must match for a resume: model sizes, data, method, loss."""
    c = OmegaConf.to_container(OmegaConf.structured(cfg))
    return {k: c[k] for k in ("method", "data", "model", "seq2seq", "loss")}


def _fit(cfg: Config, model, loss_fn: Callable, data: TensorDict,
         validate: Callable[[], dict], key: Callable[[dict], tuple]) -> dict:
    """The shared epoch loop: minibatches without replacement, Adam, clipping, selection."""
    run = _Run(cfg)
    optim = torch.optim.Adam(model.parameters(), lr=cfg.optim.lr)
    epoch0, best, history = 0, None, []
    if run.resumed is not None:
        model.load_state_dict(run.resumed["model"]["state_dict"])
        optim.load_state_dict(run.resumed["optim"])
        torch.set_rng_state(run.resumed["rng"])
        epoch0, best, history = (run.resumed[k] for k in ("epoch", "best", "history"))
        print(f"resumed {run.last} at epoch {epoch0}")
    rb = ReplayBuffer(storage=LazyTensorStorage(len(data)), sampler=SamplerWithoutReplacement(),
                      batch_size=cfg.optim.batch_size)
    rb.extend(data)
    steps = math.ceil(len(data) / cfg.optim.batch_size)
    for epoch in range(epoch0, cfg.optim.epochs):
        model.train()
        t0, sums = time.monotonic(), {}
        for _ in range(steps):
            losses = loss_fn(rb.sample())
            total = sum(v for k, v in losses.items() if k.startswith("loss_"))
            optim.zero_grad()
            total.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.optim.grad_clip)
            optim.step()
            for k, v in losses.items():
                sums[k] = sums.get(k, 0.0) + float(v.detach()) / steps
        model.eval()
        metrics = validate()
        score = key(metrics)
        improved = best is None or score > tuple(best)
        if improved:
            best = score
            save_checkpoint(repo_path(cfg.run.export),
                            model.payload(epoch=epoch + 1, val=metrics, method=cfg.method))
        row = {**{f"train/{k}": v for k, v in sums.items()},
               **{f"val/{k}": v for k, v in metrics.items()}, "time/epoch_s": time.monotonic() - t0}
        run.logger.log_metrics(row, step=epoch + 1)
        history.append({"epoch": epoch + 1, **row})
        print(f"epoch {epoch + 1:3d} " + " ".join(
            f"{k.split('/')[-1]}={v:.4g}" for k, v in row.items()) + (" *" if improved else ""),
              flush=True)
        run.save(model, optim, epoch + 1, best, history)
        if run.out_of_time():
            print(f"stopping: run.max_minutes={cfg.run.max_minutes} reached")
            break
    run.logger.close()
    return {"best": best, "history": history, "checkpoint": str(repo_path(cfg.run.export)),
            "run_dir": str(run.dir)}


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


def _trim(batch: TensorDict, **keys: str) -> TensorDict:
    """Cut padding: ``tokens`` to the longest ``length``, each of ``keys`` to its last non-PAD."""
    out = batch.clone(False)
    out.set("tokens", batch["tokens"][:, : int(batch["length"].max())])
    for k in keys:
        ids = batch[k]
        width = int((ids != 0).long().sum(1).max()) if ids.numel() else 1
        out.set(k, ids[:, : max(width, 1)])
    return out


def parser_val_metrics(parser: Parser, commands: Sequence[Command], mode: str = "greedy"
                       ) -> dict[str, float]:
    """Exact (semantic equivalence) and Exec (all demo traces accepted) of ``mode`` parses."""
    preds = parser.parse([c.sentence for c in commands], mode=mode)
    exact = sum(equivalent(p, c.parsed) for p, c in zip(preds, commands, strict=True))
    execs = sum(accepts_all(p, [d.trace for d in c.demos])
                for p, c in zip(preds, commands, strict=True))
    n = max(len(commands), 1)
    return {"exact": exact / n, "exec": execs / n}


def train_supervised(cfg: Config) -> dict:
    """``J = -1/B Σ_b log p(z_b | x_b) + α · (-1/B Σ_b log p(x_b | x_b))`` (teacher forcing).

    Selection: the epoch with the best validation (Exact, Exec), greedy decoding.
    """
    train, val = _splits(cfg, need_formula=True)
    parser = Parser(WordVocab.build(c.sentence for c in train), cfg.model)
    print(parser.init_embeddings())
    data = formula_dataset(parser, train, cfg.model.max_len)
    loss = SupervisedLoss(parser, cfg.loss.gen_coeff, max_len=cfg.model.max_len)
    print(f"parser: {sum(p.numel() for p in parser.parameters()):,} parameters, "
          f"{len(parser.words)} words, {len(train)} train / {len(val)} val commands")
    return _fit(cfg, parser, lambda b: loss(_trim(b, target="target")), data,
                lambda: parser_val_metrics(parser, val),
                lambda m: (m["exact"], m["exec"]))


# ---- seq2seq baseline ------------------------------------------------------------------


def demo_dataset(agent: Seq2SeqAgent, commands: Sequence[Command]) -> TensorDict:
    """One row per (command, demonstration): sentence ids, start map, padded actions."""
    rows = [(c, d) for c in commands for d in c.demos]
    tokens, length = agent.words.encode_batch([c.sentence for c, _ in rows],
                                              agent.config.max_words)
    grid, agent_pos, facing = maps_to_layout([d.map for _, d in rows])
    actions = torch.zeros(len(rows), W.HORIZON, dtype=torch.int64)
    for i, (_, d) in enumerate(rows):
        actions[i, : len(d.actions)] = torch.tensor([ACTIONS.index(a) for a in d.actions])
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
    train, val = _splits(cfg, need_formula=True)
    agent = Seq2SeqAgent(WordVocab.build(c.sentence for c in train), cfg.seq2seq)
    print(agent.init_embeddings())
    data = demo_dataset(agent, train)

    def loss(b: TensorDict) -> dict:
        b = _trim(b)
        h = int(b["n_actions"].max())
        return {"loss_nll": agent.nll(b["tokens"], b["length"],
                                      (b["grid"], b["agent"], b["facing"]),
                                      b["actions"][:, :h], b["n_actions"])}

    return _fit(cfg, agent, loss, data, lambda: seq2seq_plan(agent, val),
                lambda m: (m["plan"],))


METHODS: dict[str, Callable[[Config], dict]] = {
    "supervised": train_supervised,
    "seq2seq": train_seq2seq,
}


def run(cfg: Config) -> dict:
    setup(cfg.seed, cfg.threads)
    if cfg.method not in METHODS:
        raise ConfigError(f"method={cfg.method!r} is not available; known: {', '.join(METHODS)}")
    return METHODS[cfg.method](cfg)


__all__ = ["METHODS", "Config", "demo_dataset", "formula_dataset", "parser_val_metrics", "run",
           "seq2seq_plan", "train_seq2seq", "train_supervised"]
