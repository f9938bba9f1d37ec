"""The written results of the pipeline (``python -m ltl_torchrl.trainer``): :func:`write_eval`
scores a parser checkpoint beside the Random baseline into ``eval.json`` and ``eval.md`` (its
``eval`` section), then :func:`write_report` writes ``report.md`` beside them (its ``report``
section), with:

- the results table (``eval.json``, as the evaluation printed it);
- ``parser_curve.png``: validation Exact / Exec and the training loss of the parser run
  against epochs, from its CSV scalars (``<parser_run>/csv/<name>/scalars``, read with
  :func:`ltl_torchrl.eval.curves.read_scalars`);
- ``track_<k>.png`` for ``tracks`` test commands (distinct classes first), like the paper's
  Figure 2: the demo map (:func:`~ltl_torchrl.envs.render.render_rgb`) with the robot's path
  over the cell centres. The path is the planner's greedy episode under the *predicted*
  formula (``planner_api.rollout``, actions replayed with the world rules) when the evaluation
  had a planner, else the demonstration (and the caption says so).
"""

from __future__ import annotations

import json
import textwrap
from collections.abc import Sequence
from pathlib import Path

import torch

from ltl_torchrl.data import Command, load_commands
from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.maps import Map, maps_to_layout
from ltl_torchrl.envs.render import render_rgb
from ltl_torchrl.eval.curves import plot_scalars, pyplot
from ltl_torchrl.eval.metrics import format_table
from ltl_torchrl.eval.parser import evaluate
from ltl_torchrl.ltl import ACTIONS, accepts, ground, parse
from ltl_torchrl.runtime import require_file

CELL = 32  # render_rgb pixels per cell


def write_eval(out: str | Path, checkpoint: str | Path, split: str | Path,
               planner: str | Path | None = None, *, decode: str = "beam", beam: int = 10,
               random: bool = True, classes: bool = True, seed: int = 0) -> dict:
    """Score the parser ``checkpoint`` on ``split`` (:func:`~ltl_torchrl.eval.parser.evaluate`,
    as ``python -m ltl_torchrl.eval parser`` does) beside the Random baseline (``random``), and
    write ``<out>/eval.json`` (the reports, predictions included) and ``eval.md``
    (:func:`~ltl_torchrl.eval.metrics.format_table`, per class too with ``classes``). Plan
    needs a planner: ``planner`` is used when the file exists, otherwise Plan is skipped and
    the note says so. Returns ``{"reports": {row: report}, "table", "note", ...}``."""
    from ltl_torchrl.models import load_parser, load_planner

    out, checkpoint, split = Path(out), Path(checkpoint), Path(split)
    commands = load_commands(split, require_formula=True)
    parser = load_parser(checkpoint)
    planner_file = Path(planner) if planner else None
    if planner_file is not None and planner_file.is_file():
        planner, note = load_planner(planner_file), f"Plan with the planner {planner_file}."
    else:
        planner = None
        note = (f"Plan skipped: no planner checkpoint at {planner_file} "
                "(train one with `python -m ltl_torchrl.trainer --config-name planner`).")
    reports = {"parser": evaluate(commands, parser=parser, planner=planner, decode=decode,
                                  beam=beam, seed=seed)}
    if random:
        reports["random"] = evaluate(commands, planner=planner, seed=seed,
                                     max_len=parser.config.max_len)
    rows = {r["model"]: r for r in reports.values()}
    table = format_table(rows)  # overall rows (the summary)
    table_classes = format_table(rows, classes=True) if classes else table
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
    return result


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


def write_report(out: str | Path, parser_run: str | Path, k: int = 3) -> dict:
    """Write ``<out>/report.md`` and its PNGs from ``<out>/eval.json`` (the evaluation's
    result), the learning curve from the run directory ``parser_run`` and ``k`` execution
    tracks; returns their paths. A missing ``eval.json`` is a ConfigError."""
    out, parser_run = Path(out), Path(parser_run)
    result = json.loads(require_file(out / "eval.json", "eval result (run the evaluation)")
                        .read_text())
    lines = ["# Report", "",
             f"Parser `{result['checkpoint']}` on `{result['split']}` "
             f"({result['n_commands']} commands; percent).", "",
             result.get("table_classes", result["table"]), "",
             result["note"], ""]
    curve = plot_parser_curve(parser_run, out / "parser_curve.png")
    lines += ["## Parser learning curve", ""]
    lines += ([f"![parser learning curve]({curve.name})", "",
               f"From the CSV scalars of `{parser_run}`.", ""] if curve else
              [f"No CSV scalars under `{parser_run}/csv` (the checkpoint was "
               "reused without its run directory): no curve.", ""])
    panels, note = tracks(result, out, k)
    lines += ["## Execution tracks (cf. the paper's Figure 2)", "", note, ""]
    for png, caption in panels:
        lines += [f"![{png.stem}]({png.name})", "", caption, ""]
    report = out / "report.md"
    report.write_text("\n".join(lines))
    print(f"[report] wrote {report}")
    return {"report": str(report), "table": result["table"],
            "pngs": [str(p) for p in ([curve] if curve else []) + [p for p, _ in panels]]}
