"""Stage ``eval``: score a parser checkpoint on a split beside the Random baseline
(docs/spec.md §6).

``python -m ltl_torchrl.trainer --config-name eval [checkpoint=...] [split=...]`` writes
``<run.root>/<run.name>/eval.json`` (the reports of :func:`ltl_torchrl.eval.parser.evaluate`,
predictions included) and ``eval.md`` (:func:`ltl_torchrl.eval.metrics.format_table`).
Plan needs a planner: ``planner`` is used when the file exists, otherwise Plan is skipped and
the note says so. A missing checkpoint or split is a ConfigError before anything runs.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

from ltl_torchrl.data import load_commands
from ltl_torchrl.eval.metrics import format_table
from ltl_torchrl.eval.parser import evaluate
from ltl_torchrl.models import load_parser, load_planner
from ltl_torchrl.runtime import repo_path, require_file, run_dir, save_config, setup


@dataclass
class RunConfig:
    root: str = "runs"
    name: str = "eval"


@dataclass
class Config:
    """The ``eval`` stage (``configs/eval.yaml``); relative paths are from the repo root."""

    checkpoint: str = "checkpoints/parser-supervised.pt"
    split: str = "data/machine/test.jsonl"
    planner: str = "checkpoints/planner.pt"  # Plan is skipped (with a note) when missing
    decode: str = "beam"  # beam | greedy
    beam: int = 10
    random: bool = True  # add the Random baseline row
    classes: bool = True  # per-class rows in eval.md
    seed: int = 0
    threads: int = 1
    run: RunConfig = field(default_factory=RunConfig)


def run(cfg: Config) -> dict:
    """Evaluate; returns ``{"reports": {row: report}, "table", "note", "dir", ...}``."""
    checkpoint = require_file(repo_path(cfg.checkpoint), "parser checkpoint")
    split = require_file(repo_path(cfg.split), "split")
    setup(cfg.seed, cfg.threads)
    out = run_dir(repo_path(cfg.run.root), cfg.run.name)
    save_config(cfg, out)
    commands = load_commands(split, require_formula=True)
    parser = load_parser(checkpoint)
    planner_file = repo_path(cfg.planner) if cfg.planner else None
    if planner_file is not None and planner_file.is_file():
        planner, note = load_planner(planner_file), f"Plan with the planner {planner_file}."
    else:
        planner = None
        note = (f"Plan skipped: no planner checkpoint at {planner_file} "
                "(train one with `python -m ltl_torchrl.trainer --config-name planner`).")
    reports = {"parser": evaluate(commands, parser=parser, planner=planner, decode=cfg.decode,
                                  beam=cfg.beam, seed=cfg.seed)}
    if cfg.random:
        reports["random"] = evaluate(commands, planner=planner, seed=cfg.seed,
                                     max_len=parser.config.max_len)
    rows = {r["model"]: r for r in reports.values()}
    table = format_table(rows)  # overall rows (the summary)
    table_classes = format_table(rows, classes=True) if cfg.classes else table
    result = {"checkpoint": str(checkpoint), "split": str(split),
              "planner": str(planner_file) if planner is not None else None, "note": note,
              "n_commands": len(commands), "reports": reports, "table": table,
              "table_classes": table_classes}
    (out / "eval.json").write_text(json.dumps(result, indent=2, sort_keys=True))
    (out / "eval.md").write_text(
        f"# Evaluation: {checkpoint.name} on {split}\n\n{table_classes}\n\n"
        f"{len(commands)} commands; metrics in percent; {note}\n")
    print(table_classes)
    print(f"[eval] {note} Wrote {out / 'eval.json'} and {out / 'eval.md'}")
    return {**result, "dir": str(out)}
