"""Stage ``data``: generate a dataset (docs/spec.md §3) into ``out``, skipped when it is already
there."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ltl_torchrl.data import dataset_stats, generate, load_commands, stats_table
from ltl_torchrl.data.io import SPLITS
from ltl_torchrl.trainer.common import repo_path, setup


@dataclass
class Config:
    """The ``data`` stage (``configs/data.yaml``)."""

    out: str = "data/machine"  # relative paths are from the repo root
    variant: str = "machine"  # machine | open | everyday
    seed: int = 0
    num_commands: int = 1000
    demos: int = 3
    negation: bool = False
    overwrite: bool = False  # regenerate even if the split files exist
    threads: int = 1


def run(cfg: Config) -> Path:
    """Generate (or reuse) the dataset; returns its directory."""
    setup(cfg.seed, cfg.threads)
    out = repo_path(cfg.out)
    if not cfg.overwrite and all((out / f"{s}.jsonl").is_file() for s in SPLITS):
        stats = dataset_stats({s: load_commands(out / f"{s}.jsonl") for s in SPLITS})
        print(f"[data] reusing {out} (overwrite=true regenerates it)")
    else:
        ds = generate(
            num_commands=cfg.num_commands,
            demos=cfg.demos,
            variant=cfg.variant,
            seed=cfg.seed,
            negation=cfg.negation,
            progress=True,
        )
        ds.save(out)
        stats = ds.stats
        print(f"[data] wrote {out}")
    print(stats_table(stats))
    return out
