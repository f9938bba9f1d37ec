"""Generate ``docs/results.md`` (+ ``docs/results_*.png``) from the committed checkpoints.

    python scripts/results.py [--out docs/results.md] [--planner checkpoints/planner.pt]
        [--splits machine,open] [--quick [N]] [--checkpoints DIR] [--data DIR] [--runs DIR]
        [--decode beam|greedy] [--beam 10]

For every split (``<data>/<split>/test.jsonl``; a missing one is an error) it scores the rows
Random, Supervised, RL, RL+gen, IML, IML+gen, IML with the episode-end reward
(``weak.early_factor=0``, beyond the paper), IML+gen with the describer's ranking of the
memory (``weak.describe=1``, beyond the paper), the same with the describer's local search
around the memory (``weak.edits=4``, beyond the paper), IML+gen with the rational
demonstrator's reward, the object names learned from the demonstrations, the memory seeded by
specification mining and ordered by the word-alignment lexicon, long commands learned from
recombined short ones (``parser-weak.pt``, the release; on the open split without those two,
every word read by its frozen GloVe vector; docs/weak.md), the end-to-end seq2seq
baseline, the named
objects (the disjunction of the true formula's atoms: what Exec rewards without any temporal
meaning) and the true formulas (Plan's ceiling for the planner) with
:func:`ltl_torchrl.eval.parser.evaluate` (masked beam search, width 10), beside the paper's
figures (docs/spec.md §6). The machine split reads
``<checkpoints>/parser-<tag>.pt``, any other split ``parser-<tag>-<split>.pt``; a missing
checkpoint gives a "not trained" row and a warning. It adds a per-class table (Exec / Exact)
per split and the learning curves (validation Exec / Exact, training reward) of the weakly
supervised run directories ``<runs>/parser-<tag>[-<split>]`` that exist. The tables are
printed too. ``--quick N`` scores the first N commands of each split only (smoke tests).
Errors print one ``error:`` line and exit 2.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch  # noqa: E402

from ltl_torchrl.data import load_commands  # noqa: E402
from ltl_torchrl.eval.curves import plot_scalars  # noqa: E402
from ltl_torchrl.eval.metrics import METRICS, format_table  # noqa: E402
from ltl_torchrl.eval.parser import GOLD, evaluate, load_model  # noqa: E402
from ltl_torchrl.models import load_planner  # noqa: E402
from ltl_torchrl.train.checkpoint import CheckpointError  # noqa: E402

#: (row name, checkpoint tag); tag None: Random, a key of ``GOLD``: made from the true formulas.
ROWS = [("Random", None), ("Supervised", "supervised"), ("RL", "rl"), ("RL+gen", "rl-gen"),
        ("IML", "iml"), ("IML+gen", "iml-gen"), ("IML, episode-end reward", "iml-end"),
        ("IML+gen, describer-ranked memory", "iml-desc"),
        ("IML+gen, describer + local search", "iml-search"),
        ("IML+gen, rational reward + named objects + mined memory (machine: + lexicon + "
         "recombination; open: frozen GloVe)",
         "weak"),
        ("End-to-end baseline", "seq2seq"),
        ("Named objects (OR of the atoms)", "objects"), ("True formulas", "truth")]
WEAK = ("rl", "rl-gen", "iml", "iml-gen", "iml-end", "iml-desc", "iml-search", "weak")
CLASSES = ("guarantee", "safety", "obligation", "recurrence", "persistence", "reactivity")

#: The paper's figures (docs/spec.md §6, percent): machine-generated and human-written test sets.
PAPER = {
    "machine": {
        "Supervised": {"exec": 94.7, "plan": 36.7, "seq": 94.9, "exact": 91.3},
        "RL": {"exec": 82.0, "plan": 41.3, "seq": 22.9, "exact": 8.7},
        "RL+gen": {"exec": 83.3, "plan": 41.3, "seq": 23.9, "exact": 8.7},
        "IML": {"exec": 81.3, "plan": 32.2, "seq": 14.0, "exact": 2.0},
        "IML+gen": {"exec": 85.3, "plan": 34.9, "seq": 15.0, "exact": 4.0},
        "End-to-end baseline": {"plan": 18.7},
    },
    "open": {  # the paper's human-written set
        "Random": {"exec": 16.3, "plan": 17.5},
        "RL+gen": {"exec": 79.3, "plan": 43.3},
        "IML+gen": {"exec": 83.3, "plan": 31.8},
        "End-to-end baseline": {"plan": 22.0},
    },
}
SPLIT_TITLES = {
    "machine": "Machine-generated test split",
    "open": "Open-lexicon test split (our stand-in for the paper's human-written set)",
}
RANDOM_BUDGET = 20  # formula length budget of the Random baseline (docs/parser.md)


class ResultsError(ValueError):
    """A missing split or another input problem: one ``error:`` line, exit 2."""


def suffix(split: str) -> str:
    return "" if split == "machine" else f"-{split}"


def checkpoint_path(checkpoints: Path, tag: str, split: str) -> Path:
    return checkpoints / f"parser-{tag}{suffix(split)}.pt"


def cell(agg: dict, metric: str) -> str:
    """The percent cell of :func:`~ltl_torchrl.eval.metrics.format_table`."""
    return f"{100 * agg[metric]:.1f}" if metric in agg else "–"


def paper_cell(split: str, row: str, metric: str) -> str:
    v = PAPER.get(split, {}).get(row, {}).get(metric)
    return "–" if v is None else f"*{v:.1f}*"


def score_split(split: str, commands: Sequence, checkpoints: Path, planner, beam: int,
                decode: str = "beam") -> tuple[dict, list[str]]:
    """``{row: report or {"missing": reason}}`` for every row of ``ROWS``, and warnings."""
    reports, warnings = {}, []
    for name, tag in ROWS:
        if tag is None:
            rep = evaluate(commands, planner=planner, max_len=RANDOM_BUDGET, seed=0)
        elif tag in GOLD:
            rep = evaluate(commands, planner=planner, gold=tag)
        else:
            path = checkpoint_path(checkpoints, tag, split)
            if not path.is_file():
                msg = f"{name} on {split}: {path} does not exist — row 'not trained'"
                print(f"warning: {msg}", file=sys.stderr)
                warnings.append(f"**{name}**: not trained (no `{path}`).")
                reports[name] = {"missing": "not trained", "checkpoint": str(path)}
                continue
            try:
                parser, agent = load_model(str(path))
            except (CheckpointError, OSError, RuntimeError, KeyError) as err:
                print(f"warning: {name} on {split}: cannot load {path}: {err}", file=sys.stderr)
                warnings.append(f"**{name}**: unreadable checkpoint `{path}` ({err}).")
                reports[name] = {"missing": "unreadable checkpoint", "checkpoint": str(path)}
                continue
            rep = evaluate(commands, parser=parser, agent=agent,
                           planner=planner if agent is None else None, decode=decode,
                           beam=beam)
            rep["checkpoint"] = str(path)
        reports[name] = rep
        print(f"[results] {split}: {name} in {rep['seconds']:.1f} s", file=sys.stderr,
              flush=True)
    return reports, warnings


def main_table(split: str, reports: dict) -> str:
    """Ours (percent) beside the paper's figures (italic; – where the paper has none)."""
    head = ("| | n | " + " | ".join(m.capitalize() for m in METRICS) + " | "
            + " | ".join(f"paper {m.capitalize()}" for m in METRICS) + " |")
    lines = [head, "|---|---:|" + "---:|" * 2 * len(METRICS)]
    for name, rep in reports.items():
        paper = [paper_cell(split, name, m) for m in METRICS]
        if "missing" in rep:
            ours = [rep["missing"]] + [""] * (len(METRICS) - 1)
            n = "–"
        else:
            agg = rep["overall"]
            ours, n = [cell(agg, m) for m in METRICS], str(agg["n"])
        lines.append(f"| {name} | {n} | " + " | ".join(ours + paper) + " |")
    return "\n".join(lines)


def class_table(reports: dict) -> str:
    """Exec / Exact per class (columns) for each scored model (rows)."""
    scored = {k: r for k, r in reports.items() if "missing" not in r}
    present = {c for r in scored.values() for c in r["by_class"]}
    classes = [c for c in CLASSES if c in present] + sorted(present - set(CLASSES))
    if not classes:
        return "(no commands)"
    sizes = next(iter(scored.values()))["by_class"]
    head = "| Exec / Exact | " + " | ".join(f"{c} (n={sizes[c]['n']})" for c in classes) + " |"
    lines = [head, "|---|" + "---:|" * len(classes)]
    for name, rep in reports.items():
        if "missing" in rep:
            cells = [rep["missing"]] + [""] * (len(classes) - 1)
        else:
            cells = []
            for c in classes:
                agg = rep["by_class"].get(c)
                cells.append("–" if agg is None else
                             f"{cell(agg, 'exec')} / {cell(agg, 'exact')}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot_curves(runs: Path, split: str, out_dir: Path) -> list[tuple[str, Path]]:
    """One PNG per weakly supervised run directory of ``split`` that logged scalars."""
    pngs = []
    for tag in WEAK:
        run = runs / f"parser-{tag}{suffix(split)}"
        if not run.is_dir():  # keep the curve drawn when the run was here, if there is one
            kept = out_dir / f"results_curve_{run.name}.png"
            if kept.is_file():
                pngs.append((run.name, kept))
            continue
        png = plot_scalars(run, out_dir / f"results_curve_{run.name}.png",
                           ("val/exec", "val/exact"), ("train/reward",),
                           right_label="training reward (mean R(z, E) of samples)",
                           title=f"Weakly supervised learning curve: {run.name}")
        if png is None:
            print(f"warning: {run} has no CSV scalars: no learning curve", file=sys.stderr)
        else:
            pngs.append((run.name, png))
    return pngs


def results(out: str | Path = "docs/results.md", planner: str | None = "checkpoints/planner.pt",
            splits: Sequence[str] = ("machine", "open"), quick: int | None = None, *,
            checkpoints: str | Path = "checkpoints", data: str | Path = "data",
            runs: str | Path = "runs", beam: int = 10, decode: str = "beam",
            command: str | None = None) -> dict:
    """Score every split, write ``out`` and its PNGs beside it; returns
    ``{"markdown": text, "reports": {split: {row: report}}, "pngs": [...]}``."""
    torch.set_num_threads(1)
    out, checkpoints, data, runs = Path(out), Path(checkpoints), Path(data), Path(runs)
    paths = {s: data / s / "test.jsonl" for s in splits}
    for s, p in paths.items():
        if not p.is_file():
            raise ResultsError(f"split {s!r}: {p} does not exist (generate it with "
                               f"`python -m ltl_torchrl.data generate --out {data / s} ...`)")
    commands = {s: load_commands(p, require_formula=True)[:quick] for s, p in paths.items()}
    net, planner_note = None, "Plan skipped: no planner given (`--planner`)."
    if planner:
        if Path(planner).is_file():
            net, planner_note = load_planner(planner), f"Plan with the planner `{planner}`."
        else:
            planner_note = f"Plan skipped: no planner checkpoint at `{planner}`."
            print(f"warning: {planner_note}", file=sys.stderr)
    out.parent.mkdir(parents=True, exist_ok=True)
    now = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    command = command or "python scripts/results.py"
    md = ["# Results: the parsers on the test splits", "",
          f"Generated by `{command}` on {now}. {planner_note} Parsers decode with "
          + (f"masked beam search (width {beam})" if decode == "beam" else
             "masked greedy decoding") + "; Random draws a valid token uniformly at every step "
          f"(budget {RANDOM_BUDGET}, seed 0); the end-to-end baseline (seq2seq, no formula) "
          "acts greedily and is scored by Plan only; *True formulas* runs the planner on the "
          "gold formulas, so its Plan is the ceiling this planner puts on every parser; "
          "*Named objects* is the disjunction of the gold formula's atoms (grounded: walk "
          "towards one of the named objects until you reach it), a formula without any "
          "temporal meaning, to show how much Exec a parser gets for naming the objects. "
          "Metrics in percent (docs/spec.md §6): Exec and Seq / Exact per command, Plan per "
          "environment (command × demonstration map). Paper figures (Wang et al. 2020, "
          "docs/spec.md §6) in italics beside ours; – where the paper gives none. Our open-lexicon "
          "split plays the role of the paper's human-written set: its paper columns are the "
          "human-written figures."
          + (f" **Quick run: the first {quick} commands of each split only.**" if quick
             else ""), ""]
    all_reports, pngs = {}, []
    for s in splits:
        cmds = commands[s]
        print(f"[results] {s}: {len(cmds)} commands from {paths[s]}", file=sys.stderr,
              flush=True)
        reports, warnings = score_split(s, cmds, checkpoints, net, beam, decode)
        all_reports[s] = reports
        n_envs = sum(len(c.demos) for c in cmds)
        title = SPLIT_TITLES.get(s, f"Split {s}")
        table, classes = main_table(s, reports), class_table(reports)
        scored = {f"{k}": r for k, r in reports.items() if "missing" not in r}
        full = format_table(scored, classes=True)
        print(f"\n## {title}: {paths[s]} ({len(cmds)} commands, {n_envs} environments)\n")
        print(table + "\n\nPer class, Exec / Exact:\n\n" + classes)
        tags = ", ".join(f"`{checkpoint_path(checkpoints, t, s).name}`"
                         for _, t in ROWS if t is not None and t not in GOLD)
        md += [f"## {title}", "",
               f"`{paths[s]}`: {len(cmds)} commands, {n_envs} environments; checkpoints "
               f"{tags} in `{checkpoints}`.", "", table, ""]
        ceiling = reports["True formulas"]["overall"].get("plan")
        if ceiling is not None:
            md += [f"With this planner the true formulas reach Plan {100 * ceiling:.1f}: no "
                   "parser can do much better on Plan (a wrong formula can still succeed by "
                   "chance), so compare Plan against this ceiling.", ""]
        if warnings:
            md += ["Missing rows: " + " ".join(warnings) + " Rerun this script once the "
                   "checkpoint exists (the documented training command writes it).", ""]
        md += ["### Per class (Exec / Exact)", "", classes, "",
               "<details><summary>All four metrics per class</summary>", "", full, "",
               "</details>", ""]
        curves = plot_curves(runs, s, out.parent)
        pngs += [p for _, p in curves]
        md += ["### Learning curves (weakly supervised runs)", ""]
        if curves:
            md += ["Validation Exec / Exact (greedy parses) and the mean training reward "
                   f"against epochs, from the CSV scalars of `{runs}/<run>/csv`.", ""]
            for name, png in curves:
                md += [f"![{name}]({os.path.relpath(png, out.parent)})", ""]
        else:
            md += [f"No weakly supervised run directory under `{runs}` for this split yet "
                   f"(`parser-{{{','.join(WEAK)}}}{suffix(s)}`): no curves.", ""]
    text = "\n".join(md)
    out.write_text(text)
    print(f"\n[results] wrote {out}" + (f" and {len(pngs)} PNGs" if pngs else ""))
    return {"markdown": text, "reports": all_reports, "pngs": [str(p) for p in pngs],
            "out": str(out)}


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python scripts/results.py",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/results.md")
    ap.add_argument("--planner", default="checkpoints/planner.pt",
                    help="planner checkpoint for Plan ('' to skip Plan)")
    ap.add_argument("--splits", default="machine,open", help="comma-separated split names")
    ap.add_argument("--quick", type=int, nargs="?", const=20, default=None, metavar="N",
                    help="score only the first N commands of each split (default N: 20)")
    ap.add_argument("--checkpoints", default="checkpoints", help="checkpoint directory")
    ap.add_argument("--data", default="data", help="data directory (<data>/<split>/test.jsonl)")
    ap.add_argument("--runs", default="runs", help="run directories (learning curves)")
    ap.add_argument("--beam", type=int, default=10)
    ap.add_argument("--decode", default="beam", choices=("beam", "greedy"))
    argv = list(sys.argv[1:] if argv is None else argv)
    args = ap.parse_args(argv)
    splits = [s.strip() for s in args.splits.split(",") if s.strip()]
    try:
        if not splits:
            raise ResultsError("--splits names no split")
        if args.quick is not None and args.quick < 1:
            raise ResultsError("--quick N needs N >= 1")
        results(args.out, args.planner, splits, args.quick, checkpoints=args.checkpoints,
                data=args.data, runs=args.runs, beam=args.beam, decode=args.decode,
                command=shlex.join(["python", "scripts/results.py", *argv]))
    except (ValueError, CheckpointError, OSError) as err:  # ResultsError, DatasetError, ...
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
