"""``method=supervised``: maximum likelihood on the true formulas, ``J = J_SUP + α J_GEN``
(:class:`~ltl_torchrl.losses.SupervisedLoss`); model selection on validation (Exact, Exec) of
greedy parses."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDict

from ltl_torchrl.data import Command
from ltl_torchrl.losses import SupervisedLoss
from ltl_torchrl.models import Parser, WordVocab
from ltl_torchrl.train.common import ConfigError
from ltl_torchrl.train.parser.config import Config, load_splits
from ltl_torchrl.train.parser.loop import (
    dataset_epochs,
    fit_epochs,
    parser_val_metrics,
    trim_padding,
)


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
    return fit_epochs(cfg, parser, dataset_epochs(cfg, parser, data,
                                                  lambda b: loss(trim_padding(b, target="target"))),
                      lambda: parser_val_metrics(parser, val),
                      lambda m: (m["exact"], m["exec"]))


__all__ = ["formula_dataset", "train_supervised"]
