"""Stage ``report``: ``<run.root>/<run.name>/report.md`` from an ``eval`` run directory.

``python -m ltl_torchrl.trainer --config-name report [run.name=...] [parser_run=...]`` writes,
beside ``eval.json``:

- the results table (``eval.json``, as ``eval`` printed it);
- ``parser_curve.png``: validation Exact / Exec and the training loss of the parser run
  against epochs, from its CSV scalars (``<parser_run>/csv/<name>/scalars``, read with
  :func:`ltl_torchrl.eval.curves.read_scalars`);
- ``track_<k>.png`` for ``tracks`` test commands (distinct classes first), like the paper's
  Figure 2: the demo map (:func:`~ltl_torchrl.envs.render.render_rgb`) with the robot's path
  over the cell centres. The path is the planner's greedy episode under the *predicted*
  formula (``planner_api.rollout``, actions replayed with the world rules) when ``eval`` had
  a planner, else the demonstration (and the caption says so).
"""

from __future__ import annotations

import json
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import torch

from ltl_torchrl.data import Command, load_commands
from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.maps import Map, maps_to_layout
from ltl_torchrl.envs.render import render_rgb
from ltl_torchrl.eval.curves import plot_scalars, pyplot
from ltl_torchrl.ltl import ACTIONS, accepts, ground, parse
from ltl_torchrl.runtime import repo_path, require_file, run_dir, setup

CELL = 32  # render_rgb pixels per cell


@dataclass
class RunConfig:
    root: str = "runs"
    name: str = "eval"  # the eval run directory: reads eval.json, writes report.md + PNGs


@dataclass
class Config:
    """The ``report`` stage (``configs/report.yaml``); relative paths are from the repo root."""

    parser_run: str = "runs/parser-supervised"  # learning curve from its csv/ scalars
    tracks: int = 3  # execution tracks (Figure 2)
    seed: int = 0
    threads: int = 1
    run: RunConfig = field(default_factory=RunConfig)


def plot_parser_curve(run: Path, out: Path) -> Path | None:
    """Validation Exact / Exec and training losses against epochs; ``None`` without scalars."""
    return plot_scalars(run, out, ("val/exact", "val/exec", "val/plan"),
                        ("train/loss_parser", "train/loss_gen", "train/loss_nll"),
                        title=f"Parser learning curve: {Path(run).name}")


def agent_path(map_: Map, actions: Sequence[int]) -> list[tuple[int, int]]:
    """The robot's cell at steps ``0..len(actions)`` (the world rules, one step at a time)."""
    world, _ = W.start(*maps_to_layout([map_]))
    cells = [tuple(int(x) for x in world.agent[0])]
    for a in actions:
        world, _ = W.step(world, torch.tensor([int(a)]))
        cells.append(tuple(int(x) for x in world.agent[0]))
    return cells


def pick_commands(commands: Sequence[Command], predictions: Sequence[str], k: int
                  ) -> list[int]:
    """``k`` indices, one per class first (in order of appearance), then any others."""
    usable = [i for i, p in enumerate(predictions) if p not in (None, "None")]
    first, seen = [], set()
    for i in usable:
        if commands[i].cls not in seen:
            seen.add(commands[i].cls)
            first.append(i)
    rest = [i for i in usable if i not in first]
    return (first + rest)[:k]


def plot_track(command: Command, prediction: str, actions: Sequence[int], source: str,
               ok: bool | None, out: Path) -> Path:
    """One Figure-2 panel: the start map, the path over cell centres, sentence + formula."""
    map_ = command.demos[0].map
    cells = agent_path(map_, actions)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5, 6))
    ax.imshow(render_rgb(map_, cell=CELL))
    xs = [c * CELL + CELL / 2 for _, c in cells]
    ys = [r * CELL + CELL / 2 for r, _ in cells]
    ax.plot(xs, ys, "-", color="tab:purple", linewidth=3, alpha=0.8)
    ax.plot(xs[0], ys[0], "o", color="tab:purple", markersize=9, label="start")
    ax.plot(xs[-1], ys[-1], "*", color="gold", markeredgecolor="k", markersize=16, label="end")
    uses = [i for i, a in enumerate(actions) if ACTIONS[int(a)] == "use"]
    if uses:
        ax.plot([xs[i] for i in uses], [ys[i] for i in uses], "s", color="white",
                markeredgecolor="k", markersize=6, label="use")
    ax.legend(loc="lower right", fontsize=7)
    ax.set_xticks([])
    ax.set_yticks([])
    verdict = "" if ok is None else (" — satisfies the true formula" if ok
                                     else " — does NOT satisfy the true formula")
    title = "\n".join(textwrap.wrap(f"“{command.sentence}”", 52))
    ax.set_title(f"{title}\npredicted: {parse(prediction).pretty()}", fontsize=9)
    ax.set_xlabel(f"{source}, {len(actions)} actions{verdict}", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def tracks(result: dict, out: Path, k: int) -> tuple[list[tuple[Path, str]], str]:
    """The ``k`` track PNGs (with their markdown captions) and a note on what they show."""
    commands = load_commands(result["split"], require_formula=True)
    preds = result["reports"]["parser"]["predictions"]
    chosen = pick_commands(commands, preds, k)
    if result.get("planner"):
        from ltl_torchrl.models import load_planner
        from ltl_torchrl.models.planner_api import rollout

        planner = load_planner(result["planner"])
        roll = rollout(planner, [parse(preds[i]) for i in chosen],
                       [commands[i].demos[0].map for i in chosen])
        runs = [(list(a), "planner under the predicted formula") for a in roll["actions"]]
        note = ("Paths: the planner's greedy episode under the predicted formula "
                f"({result['planner']}), on the first demo map of each command.")
    else:
        runs = [([ACTIONS.index(a) for a in commands[i].demos[0].actions],
                 "demonstration (no planner)") for i in chosen]
        note = ("Paths: **the demonstrations** (no planner checkpoint was available to "
                "execute the predicted formulas), on the first demo map of each command.")
    panels = []
    for n, (i, (actions, source)) in enumerate(zip(chosen, runs, strict=True), 1):
        c = commands[i]
        ok = None
        if result.get("planner"):
            from ltl_torchrl.data.replay import replay_actions

            trace = replay_actions(c.demos[0].map, [ACTIONS[a] for a in actions])
            ok = accepts(ground(c.parsed), [frozenset(s) for s in trace])
        png = plot_track(c, preds[i], actions, source, ok, out / f"track_{n}.png")
        panels.append((png, f"*{c.sentence}* ({c.cls}) — true `{c.parsed.pretty()}`, "
                            f"predicted `{parse(preds[i]).pretty()}`"))
    return panels, note


def run(cfg: Config) -> dict:
    """Write ``report.md`` and its PNGs; returns their paths."""
    out = run_dir(repo_path(cfg.run.root), cfg.run.name)
    result = json.loads(require_file(out / "eval.json", "eval result (run the eval stage)")
                        .read_text())
    setup(cfg.seed, cfg.threads)
    lines = ["# Report", "",
             f"Parser `{result['checkpoint']}` on `{result['split']}` "
             f"({result['n_commands']} commands; percent).", "",
             result.get("table_classes", result["table"]), "",
             result["note"], ""]
    curve = plot_parser_curve(repo_path(cfg.parser_run), out / "parser_curve.png")
    lines += ["## Parser learning curve", ""]
    lines += ([f"![parser learning curve]({curve.name})", "",
               f"From the CSV scalars of `{repo_path(cfg.parser_run)}`.", ""] if curve else
              [f"No CSV scalars under `{repo_path(cfg.parser_run)}/csv` (the checkpoint was "
               "reused without its run directory): no curve.", ""])
    panels, note = tracks(result, out, cfg.tracks)
    lines += ["## Execution tracks (cf. the paper's Figure 2)", "", note, ""]
    for png, caption in panels:
        lines += [f"![{png.stem}]({png.name})", "", caption, ""]
    report = out / "report.md"
    report.write_text("\n".join(lines))
    print(f"[report] wrote {report}")
    return {"report": str(report), "table": result["table"],
            "pngs": [str(p) for p in ([curve] if curve else []) + [p for p, _ in panels]]}
