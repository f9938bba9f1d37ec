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
from collections.abc import Callable, Sequence

import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement

from ltl_torchrl.data import Command
from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.actions import pad_actions
from ltl_torchrl.envs.maps import maps_to_layout
from ltl_torchrl.losses import SupervisedLoss
from ltl_torchrl.ltl import accepts, ground
from ltl_torchrl.models import Parser, WordVocab
from ltl_torchrl.models.seq2seq import Seq2SeqAgent
from ltl_torchrl.trainer.common import ConfigError, repo_path, setup
from ltl_torchrl.trainer.loop import fit_epochs, minibatch_epoch, parser_val_metrics, trim_padding
from ltl_torchrl.trainer.parser_config import Config, load_splits
from ltl_torchrl.trainer.progress import plain_library_logs
from ltl_torchrl.trainer.weak import train as train_weak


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
    tokens, length = (t.cpu() for t in parser.tokenize([c.sentence for c in commands]))
    formulas = [c.parsed for c in commands]
    longest = max(f.size for f in formulas)
    if longest > max_len:
        raise ConfigError(f"a training formula has {longest} tokens > model.max_len={max_len}")
    target = torch.as_tensor(parser.formulas.encode_batch(formulas, max_len + 1))
    return TensorDict(tokens=tokens, length=length, target=target, batch_size=[len(commands)])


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
    actions = pad_actions([d.actions for _, d in rows], W.HORIZON)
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


__all__ = ["METHODS", "Config", "demo_dataset", "formula_dataset", "run",
           "seq2seq_plan", "train_seq2seq", "train_supervised"]
