"""Stage ``pipeline`` (the default): data → parser → eval → report, one command.

``python -m ltl_torchrl.trainer [variant=open] [data.seed=0] [parser.skip_if_checkpoint=true] ...``

Each section of the config is checked against its schema before anything runs: ``data``
(:class:`DataConfig`), ``parser`` (the parser stage's), ``eval`` (:class:`EvalConfig`) and
``report`` (:class:`ReportConfig`). The steps call the library functions of the one command of
their verb: ``data`` generates the dataset with :func:`ltl_torchrl.data.generate`, as
``python -m ltl_torchrl.data generate`` does (and reuses it when its splits are there), ``parser``
is the parser stage, ``eval`` scores the checkpoint with :func:`ltl_torchrl.eval.parser.evaluate`,
as ``python -m ltl_torchrl.eval parser`` does (:func:`ltl_torchrl.eval.report.write_eval`), and
``report`` writes ``report.md`` (:func:`ltl_torchrl.eval.report.write_report`).
``configs/pipeline.yaml`` composes the sections from the schema defaults and the recipe's groups
(``method@parser``, ``weak@parser``: those of ``configs/parser_weak_rational.yaml``) and wires
them by interpolation: the parser trains on ``data.out``, ``eval`` scores ``parser.run.export``
on ``data.out/test.jsonl`` into ``runs/<name>``, and ``report`` reads that run and the parser's
run directory. The YAML is that wiring's one source: a config given as a dict
(:func:`~ltl_torchrl.cli.stages.run_stage`) is not composed and wires its sections itself (an
unset key takes its section schema's default).
``parser.skip_if_checkpoint`` (the pipeline's own key, default false: :class:`Config`) reuses an
existing ``parser.run.export`` instead of training; ``configs/pipeline.yaml`` trains (IML +
generator from the demonstrations, within ``parser.run.max_minutes``), resuming its run
directory if a previous run was interrupted.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ltl_torchrl.cli.stages import run_stage, schema
from ltl_torchrl.train.common import (
    repo_path,
    require_file,
    run_dir,
    save_config,
    setup,
    validate,
)


@dataclass
class DataConfig:
    """The pipeline's ``data`` section: generate a dataset (docs/spec.md §3) into ``out``,
    skipped when it is already there."""

    out: str = "data/machine"  # relative paths are from the repo root
    variant: str = "machine"  # machine | open | everyday
    seed: int = 0
    num_commands: int = 1000
    demos: int = 3
    negation: bool = False
    overwrite: bool = False  # regenerate even if the split files exist
    threads: int = 1


@dataclass
class RunConfig:
    root: str = "runs"
    name: str = "eval"  # eval.json, eval.md, report.md and the PNGs go to <root>/<name>


@dataclass
class EvalConfig:
    """The pipeline's ``eval`` section: score a parser checkpoint on a split beside the Random
    baseline (docs/spec.md §6); relative paths are from the repo root. A missing checkpoint or
    split is a ConfigError before anything is written."""

    checkpoint: str = "checkpoints/parser-supervised.pt"
    split: str = "data/machine/test.jsonl"
    planner: str = "checkpoints/planner.pt"  # Plan is skipped (with a note) when missing
    decode: str = "beam"  # beam | greedy | mbr (the beam reranked by execution, docs/spec.md §5.11)
    beam: int = 10
    random: bool = True  # add the Random baseline row
    classes: bool = True  # per-class rows in eval.md
    seed: int = 0
    threads: int = 1
    run: RunConfig = field(default_factory=RunConfig)


@dataclass
class ReportConfig:
    """The pipeline's ``report`` section: ``report.md`` beside the eval run's ``eval.json``."""

    parser_run: str = "runs/parser-supervised"  # learning curve from its csv/ scalars
    tracks: int = 3  # execution tracks (Figure 2)
    seed: int = 0
    threads: int = 1
    run: RunConfig = field(default_factory=RunConfig)


@dataclass
class Config:
    """The ``pipeline`` stage (``configs/pipeline.yaml``)."""

    name: str = "pipeline"  # eval + report go to <root>/<name> (configs/pipeline.yaml wires it)
    root: str = "runs"
    data: dict[str, Any] = field(default_factory=dict)
    # the parser stage's section plus the pipeline's own key (true: reuse parser.run.export)
    parser: dict[str, Any] = field(default_factory=lambda: {"skip_if_checkpoint": False})
    eval: dict[str, Any] = field(default_factory=dict)
    report: dict[str, Any] = field(default_factory=dict)


def stage_configs(cfg: Config) -> tuple[dict, dict, bool, dict, dict]:
    """``(data, parser, skip_if_checkpoint, eval, report)``: copies of the sections as given,
    the pipeline's own key taken out of ``parser``; nothing is filled in (one source per
    setting: the YAML's wiring and the schemas' defaults)."""
    data, parser, ev, rep = copy.deepcopy((cfg.data, cfg.parser, cfg.eval, cfg.report))
    skip = bool(parser.pop("skip_if_checkpoint"))
    return data, parser, skip, ev, rep


def make_data(cfg: DataConfig) -> Path:
    """The ``data`` step: generate the dataset into ``cfg.out`` (or reuse the splits there,
    unless ``overwrite``); returns its directory."""
    from ltl_torchrl.data import dataset_stats, generate, load_commands, stats_table
    from ltl_torchrl.data.io import SPLITS

    setup(cfg.seed, cfg.threads)
    out = repo_path(cfg.out)
    if not cfg.overwrite and all((out / f"{s}.jsonl").is_file() for s in SPLITS):
        stats = dataset_stats({s: load_commands(out / f"{s}.jsonl") for s in SPLITS})
        print(f"[data] reusing {out} (overwrite=true regenerates it)")
    else:
        ds = generate(num_commands=cfg.num_commands, demos=cfg.demos, variant=cfg.variant,
                      seed=cfg.seed, negation=cfg.negation, progress=True)
        ds.save(out)
        stats = ds.stats
        print(f"[data] wrote {out}")
    print(stats_table(stats))
    return out


def evaluate_parser(cfg: EvalConfig) -> dict:
    """The ``eval`` step: ``<run.root>/<run.name>/eval.json`` and ``eval.md``
    (:func:`~ltl_torchrl.eval.report.write_eval`); returns the result and its ``dir``. A
    missing checkpoint or split is a ConfigError before the run directory is made."""
    from ltl_torchrl.eval.report import write_eval

    checkpoint = require_file(repo_path(cfg.checkpoint), "parser checkpoint")
    split = require_file(repo_path(cfg.split), "split")
    setup(cfg.seed, cfg.threads)
    out = run_dir(repo_path(cfg.run.root), cfg.run.name)
    save_config(cfg, out)
    result = write_eval(out, checkpoint, split, repo_path(cfg.planner) if cfg.planner else None,
                        decode=cfg.decode, beam=cfg.beam, random=cfg.random,
                        classes=cfg.classes, seed=cfg.seed)
    return {**result, "dir": str(out)}


def report(cfg: ReportConfig) -> dict:
    """The ``report`` step: ``report.md`` and its PNGs in ``<run.root>/<run.name>``, beside
    ``eval.json`` (:func:`~ltl_torchrl.eval.report.write_report`)."""
    from ltl_torchrl.eval.report import write_report

    out = run_dir(repo_path(cfg.run.root), cfg.run.name)
    setup(cfg.seed, cfg.threads)
    return write_report(out, repo_path(cfg.parser_run), cfg.tracks)


def run(cfg: Config) -> dict:
    """Run the four steps; prints and returns the summary (table + report path)."""
    data, parser, skip, ev, rep = stage_configs(cfg)
    # every section against its schema before the first step runs (typos fail in seconds)
    data_cfg, parser_cfg, ev_cfg, rep_cfg = (validate(c, schema(s), s) for s, c in (
        ("data", data), ("parser", parser), ("eval", ev), ("report", rep)))
    times: dict[str, float] = {}

    def timed(step: str, fn, *args):
        t0 = time.monotonic()
        print(f"\n=== pipeline: {step} ===", flush=True)
        out = fn(*args)
        times[step] = time.monotonic() - t0
        return out

    timed("data", make_data, data_cfg)
    export = repo_path(parser_cfg.run.export)
    if skip and export.is_file():
        print(f"\n=== pipeline: parser === reusing {export} "
              "(parser.skip_if_checkpoint=false trains it)", flush=True)
        times["parser"] = 0.0
    else:
        timed("parser", run_stage, "parser", parser)
    result = timed("eval", evaluate_parser, ev_cfg)
    written = timed("report", report, rep_cfg)
    total = sum(times.values())
    print("\n=== pipeline: summary ===")
    print(result["table"])
    print(result["note"])
    print(f"report: {written['report']}")
    print("time: " + ", ".join(f"{k} {v:.0f} s" for k, v in times.items())
          + f"; total {total:.0f} s")
    return {"table": result["table"], "report": written["report"], "eval": result,
            "seconds": times}
