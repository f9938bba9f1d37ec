"""Stage ``pipeline`` (the default): data → parser → eval → report, one command.

``python -m ltl_torchrl.trainer [data.seed=0] [parser.skip_if_checkpoint=false] ...``

Each group of ``configs/pipeline.yaml`` (``data``, ``parser``, ``eval``, ``report``) is the
config of that stage, passed to :func:`ltl_torchrl.trainer.__main__.run_stage` (so it is
checked against the stage's schema). The pipeline only fills in the wiring the groups leave
unset: the parser trains on ``data.out``, ``eval`` scores ``parser.run.export`` on
``data.out/test.jsonl`` into ``runs/<name>``, and ``report`` reads that run and the parser's
run directory. ``parser.skip_if_checkpoint`` (the pipeline's own key) reuses an existing
``parser.run.export`` instead of training; ``configs/pipeline.yaml`` trains (IML + generator
against the committed planner, within ``parser.run.max_minutes``), resuming its run
directory if a previous run was interrupted.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ltl_torchrl.trainer.common import REPO_ROOT, run_tag, validate
from ltl_torchrl.trainer.stages import run_stage, stage_module


@dataclass
class Config:
    """The ``pipeline`` stage (``configs/pipeline.yaml``)."""

    name: str = "pipeline"  # eval + report go to <root>/<name>
    root: str = "runs"
    data: dict[str, Any] = field(default_factory=dict)
    parser: dict[str, Any] = field(default_factory=dict)
    eval: dict[str, Any] = field(default_factory=dict)
    report: dict[str, Any] = field(default_factory=dict)


def _abs(p: str) -> Path:
    q = Path(p).expanduser()
    return q if q.is_absolute() else REPO_ROOT / q


def stage_configs(cfg: Config) -> tuple[dict, dict, bool, dict, dict]:
    """``(data, parser, skip_if_checkpoint, eval, report)`` stage dicts, wiring filled in."""
    data = copy.deepcopy(cfg.data)
    parser = copy.deepcopy(cfg.parser)
    skip = bool(parser.pop("skip_if_checkpoint", True))
    data.setdefault("out", "data/machine")
    method = parser.setdefault("method", "supervised")
    parser.setdefault("data", {}).setdefault("dir", data["out"])
    prun = parser.setdefault("run", {})
    prun.setdefault("root", "runs")
    tag = run_tag(method, parser.get("model", {}).get("generator", True))
    prun.setdefault("name", f"parser-{tag}")
    prun.setdefault("export", f"checkpoints/parser-{tag}.pt")
    ev = copy.deepcopy(cfg.eval)
    ev.setdefault("checkpoint", prun["export"])
    ev.setdefault("split", str(Path(data["out"]) / "test.jsonl"))
    ev.setdefault("run", {}).setdefault("root", cfg.root)
    ev["run"].setdefault("name", cfg.name)
    rep = copy.deepcopy(cfg.report)
    rep.setdefault("parser_run", str(Path(prun["root"]) / prun["name"]))
    rep.setdefault("run", {}).update(ev["run"])
    return data, parser, skip, ev, rep


def run(cfg: Config) -> dict:
    """Run the four stages; prints and returns the summary (table + report path)."""
    data, parser, skip, ev, rep = stage_configs(cfg)
    for stage, c in (("data", data), ("parser", parser), ("eval", ev), ("report", rep)):
        # every group against its schema before the first stage runs (typos fail in seconds)
        validate(c, stage_module(stage).Config, stage)
    times: dict[str, float] = {}

    def timed(stage: str, c: dict):
        t0 = time.monotonic()
        print(f"\n=== pipeline: {stage} ===", flush=True)
        out = run_stage(stage, c)
        times[stage] = time.monotonic() - t0
        return out

    timed("data", data)
    export = _abs(parser["run"]["export"])
    if skip and export.is_file():
        print(f"\n=== pipeline: parser === reusing {export} "
              "(parser.skip_if_checkpoint=false trains it)", flush=True)
        times["parser"] = 0.0
    else:
        timed("parser", parser)
    result = timed("eval", ev)
    report = timed("report", rep)
    total = sum(times.values())
    print("\n=== pipeline: summary ===")
    print(result["table"])
    print(result["note"])
    print(f"report: {report['report']}")
    print("time: " + ", ".join(f"{k} {v:.0f} s" for k, v in times.items())
          + f"; total {total:.0f} s")
    return {"table": result["table"], "report": report["report"], "eval": result,
            "seconds": times}
