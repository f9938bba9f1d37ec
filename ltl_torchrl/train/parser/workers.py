"""The weak trainer's exploration on collector workers (docs/scaling.md): how many explore,
and the env constructor each one builds in its own process."""

from __future__ import annotations

import functools
from collections.abc import Sequence

from ltl_torchrl.envs.parse_env import FormulaRewards, ParseEnv, worker_parse_env
from ltl_torchrl.train.parser.config import Config


def collector_workers(cfg: Config) -> int:
    """Processes that explore: 1 for ``collector.kind=single``."""
    return 1 if cfg.collector.kind == "single" else cfg.collector.num_workers


def parse_envs(cfg: Config, env: ParseEnv, tokens: Sequence[Sequence[int]],
               rewards: FormulaRewards) -> ParseEnv | list[functools.partial]:
    """What the collector runs: ``env`` itself in this process, or one constructor per worker,
    each exploring every ``W``-th command (``weak.commands / W`` commands per batch), seeded
    ``1000 * seed + 1 + i`` (no two runs' workers alike)."""
    n = collector_workers(cfg)
    if cfg.collector.kind == "single":
        return env
    shape = [cfg.weak.commands // n, cfg.weak.samples]
    return [functools.partial(worker_parse_env, 1000 * cfg.seed + 1 + i, tokens, rewards,
                              vocab=env.vocab, max_len=env.max_len, batch_size=shape,
                              commands=range(i, len(tokens), n))
            for i in range(n)]
