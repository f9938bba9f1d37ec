"""``method=supervised``: maximum likelihood on the true formulas, ``J = J_SUP + α J_GEN``
(:class:`~ltl_torchrl.losses.SupervisedLoss`); model selection on validation (Exact, Exec) of
greedy parses."""

from __future__ import annotations

import json
from collections.abc import Sequence

import torch
from tensordict import TensorDict

from ltl_torchrl.data import Command, load_commands
from ltl_torchrl.data.paraphrase import grammar_pairs, held_phrasings
from ltl_torchrl.losses import SupervisedLoss
from ltl_torchrl.models import Parser, WordVocab
from ltl_torchrl.train.common import ConfigError, repo_path, require_file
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


def paraphrases(cfg: Config, train: Sequence[Command], val: Sequence[Command]
                ) -> list[Command]:
    """``data.paraphrases`` more training pairs from the grammar of ``data.dir``
    (``stats.json`` names it), seeded by ``seed``: none with a validation or test formula or
    (open variant) phrasing, none repeating a training sentence."""
    d = repo_path(cfg.data.dir)
    stats = json.loads(require_file(d / "stats.json", "dataset statistics").read_text())
    test = d / "test.jsonl"
    held = val + (load_commands(test, True) if test.is_file() else [])
    where = f"data.paraphrases={cfg.data.paraphrases} with data.dir={cfg.data.dir}"
    if "variant" not in stats:
        raise ConfigError(f"{where}: its stats.json names no grammar (a generated dataset's "
                          "does)")
    try:
        pairs = grammar_pairs(stats["variant"], cfg.data.paraphrases, cfg.seed,
                              exclude={c.formula for c in held},
                              seen={c.sentence for c in train},
                              negation=stats.get("negation", False),
                              max_size=cfg.model.max_len, phrasings=held_phrasings(stats, held))
    except ValueError as err:
        raise ConfigError(f"{where}: {err}") from None
    print(f"paraphrases: {len(pairs)} more training pairs from the {stats['variant']} grammar")
    return pairs


def train_supervised(cfg: Config) -> dict:
    """``J = -1/B Σ_b log p(z_b | x_b) + α · (-1/B Σ_b log p(x_b | x_b))`` (teacher forcing).

    Selection: the epoch with the best validation (Exact, Exec), greedy decoding.
    """
    train, val = load_splits(cfg, need_formula=True)
    if cfg.data.paraphrases:
        train = train + paraphrases(cfg, train, val)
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
