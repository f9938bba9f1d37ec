"""Parser stage: ``python -m ltl_torchrl.trainer --config-name parser [key=value ...]``.

``method`` picks the training step (one module each, the equation in its docstring):

- ``supervised`` — maximum likelihood on the true formulas, ``J = J_SUP + α J_GEN``
  (:mod:`.supervised`, :class:`~ltl_torchrl.losses.SupervisedLoss`); model selection on
  validation (Exact, Exec) of greedy parses;
- ``seq2seq`` — the end-to-end language-to-action baseline (Appendix D), teacher-forced on
  the demonstrations (:mod:`.seq2seq`); selection on validation Plan of greedy episodes;
- ``reinforce`` / ``iml`` — weak supervision from (command, demonstrations) pairs and the
  planner's reward, never a formula (:mod:`.weak`); selection on validation Exec of greedy
  parses.

Every epoch writes ``<run.root>/<run.name>/checkpoint.pt`` (atomic; a rerun of the same
command resumes from it, at epoch granularity) and, when validation improves, the best model
to ``run.export``. Scalars go to CSV (+ wandb offline / TensorBoard, ``logger.*``).
"""

from __future__ import annotations

from collections.abc import Callable

from ltl_torchrl.train.common import ConfigError, repo_path, setup
from ltl_torchrl.train.parser.config import Config
from ltl_torchrl.train.parser.seq2seq import train_seq2seq
from ltl_torchrl.train.parser.supervised import train_supervised
from ltl_torchrl.train.parser.weak import train as train_weak
from ltl_torchrl.train.progress import plain_library_logs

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
    if cfg.data.paraphrases < 0 or (cfg.data.paraphrases and cfg.method != "supervised"):
        raise ConfigError(f"data.paraphrases={cfg.data.paraphrases}: pairs without "
                          "demonstrations, >= 0 and only for method=supervised")
    if not 0 < cfg.optim.lr_decay <= 1:
        raise ConfigError(f"optim.lr_decay must be in (0, 1], got {cfg.optim.lr_decay}")
    if not cfg.run.export or repo_path(cfg.run.export).is_dir():
        raise ConfigError(f"run.export={cfg.run.export!r} must name a file: the parser with the "
                          "best validation Exec is written there every time it improves")
    return METHODS[cfg.method](cfg)


__all__ = ["METHODS", "Config", "run"]
