"""Evaluate a planner checkpoint: greedy success per class, beside a random policy and the oracle.

    python -m ltl_torchrl.eval planner --checkpoint checkpoints/planner.pt \\
        (--formulas FILE | --split FILE.jsonl) [--episodes N] [--seed S] [--json]

- ``--formulas FILE``: one infix formula (ungrounded, canonical syntax) per line; blank lines
  and ``#`` comments are skipped. Each formula runs ``--episodes`` episodes (default 10), each on
  a fresh map on which the BFS oracle satisfies it within the horizon (maps drawn by the
  docs/spec.md §2.5 rules, objects the formula names always placed; the formula must not hold
  at step 0). A formula with no such map among the candidates drawn is reported under
  ``skipped``. Classes
  are the everyday grammar's constructions (``ltl.construction``: ``sequence``, ``until``,
  ``avoid``), then the syntactic ones (``ltl.syntactic_class``), else ``general``.
- ``--split FILE``: JSON Lines with ``formula``, ``class`` (optional) and ``demos: [{"map": ...},
  ...]`` (a dataset split such as ``data/machine/test.jsonl``, or the held-out sets a planner run
  writes to ``runs/<name>/heldout.jsonl``); every demo map is one episode (at most
  ``--episodes`` per line when given). The demonstrations prove feasibility.

Reported: the planner's greedy success rate (overall and per class), the same for the uniform
random policy (one sample per episode, ``--seed``), and the oracle, which is 100% by
construction (every episode is on a map where it found a demonstration); with
``--window-expert MAPS``, the window-limited expert of :mod:`ltl_torchrl.data.belief` (what a
policy that knows only the cells seen so far can reach). Bad inputs (missing
or foreign checkpoint, unparsable line) print one ``error:`` line and exit with status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import torch

from ltl_torchrl.data.belief import belief_rollout
from ltl_torchrl.envs.maps import Map, maps_to_layout
from ltl_torchrl.eval.curves import plot_scalars, read_scalars
from ltl_torchrl.ltl import LTLSyntaxError, construction, parse, syntactic_class
from ltl_torchrl.models.planner import CompositionalPlanner
from ltl_torchrl.models.planner_checkpoint import load_planner
from ltl_torchrl.models.planner_episodes import (
    GENERAL,
    EvalItem,
    draw_feasible_maps,
    run_episodes,
    success_table,
    uniform_policy,
)


class EvalError(ValueError):
    """A bad input of the evaluation CLI (one line, exit status 2)."""


def load_checkpoint_planner(path: str | Path) -> CompositionalPlanner:
    """The planner in ``path`` (an exported planner or a training checkpoint)."""
    p = Path(path)
    if not p.is_file():
        raise EvalError(f"checkpoint {p} does not exist")
    try:
        return load_planner(p)
    except (ValueError, KeyError, RuntimeError) as err:
        msg = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise EvalError(f"checkpoint {p} is not a usable planner checkpoint: {msg}") from None
    except Exception as err:  # unreadable file (pickle, zip, EOF errors)
        first = (str(err).splitlines() or [type(err).__name__])[0][:200]
        raise EvalError(f"checkpoint {p} is not a readable torch file ({first})") from None


def read_formulas(path: str | Path) -> list[tuple[int, str]]:
    """``(line number, canonical formula text)`` for each formula line of ``path``."""
    p = Path(path)
    if not p.is_file():
        raise EvalError(f"formula file {p} does not exist")
    out = []
    for number, text in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
        text = text.split("#", 1)[0].strip()
        if not text:
            continue
        try:
            f = parse(text)
        except LTLSyntaxError as err:
            first, shown = str(err).splitlines()[0], text if len(text) <= 80 else text[:77] + "..."
            raise EvalError(f"{p}:{number}: cannot parse formula {shown!r}: {first}") from None
        out.append((number, str(f)))
    if not out:
        raise EvalError(f"formula file {p} has no formula")
    return out


def items_from_formulas(path: str | Path, episodes: int, seed: int,
                        candidates: int = 16) -> tuple[list[EvalItem], list[str]]:
    """Episodes on fresh feasible maps for each formula of ``path``; and the skipped ones."""
    formulas = read_formulas(path)
    gen = torch.Generator().manual_seed(seed)
    parsed = [parse(f) for _, f in formulas for _ in range(episodes)]
    found = draw_feasible_maps(parsed, gen, candidates)
    items, skipped = [], []
    for k, (number, text) in enumerate(formulas):
        hits = [h for h in found[k * episodes:(k + 1) * episodes] if h is not None]
        if not hits:
            skipped.append(f"{path}:{number}: {text}")
            continue
        f = parse(text)
        cls = construction(f) or syntactic_class(f) or GENERAL
        items += [EvalItem(text, cls, m, actions) for m, actions in hits]
    return items, skipped


def items_from_split(path: str | Path, episodes: int | None) -> list[EvalItem]:
    """One episode per demo map of each line of a ``--split`` JSON Lines file."""
    p = Path(path)
    if not p.is_file():
        raise EvalError(f"split file {p} does not exist")
    items = []
    for number, text in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
        if not text.strip():
            continue
        where = f"{p}:{number}"
        try:
            obj = json.loads(text)
            formula = str(parse(obj["formula"]))
            demos = obj["demos"]
            maps = [Map.from_json(d["map"]) for d in demos][:episodes]
        except json.JSONDecodeError as err:
            raise EvalError(f"{where}: not JSON ({err.msg})") from None
        except LTLSyntaxError as err:
            raise EvalError(f"{where}: cannot parse formula: {str(err).splitlines()[0]}") from None
        except (KeyError, TypeError) as err:
            raise EvalError(f"{where}: needs 'formula' and 'demos': [{{'map': ...}}] "
                            f"({type(err).__name__}: {err})") from None
        except ValueError as err:
            raise EvalError(f"{where}: bad map: {err}") from None
        if not maps:
            raise EvalError(f"{where}: no demos")
        f = parse(formula)
        cls = obj.get("class") or construction(f) or syntactic_class(f) or GENERAL
        items += [EvalItem(formula, cls, m) for m in maps]
    if not items:
        raise EvalError(f"split file {p} has no episode")
    return items


def evaluate_items(net: CompositionalPlanner, items: Sequence[EvalItem], seed: int,
                   expert_maps: int = 0) -> dict:
    """Planner (greedy) vs random policy vs oracle on ``items``: rates overall and per class;
    with ``expert_maps`` > 0 also the window-limited expert (``data.belief``) over that many
    consistent maps per step."""
    ok, lengths = run_episodes(net, items, greedy=True)
    rnd, _ = run_episodes(uniform_policy(net.config), items, greedy=False, seed=seed)
    planner, random_ = success_table(items, ok), success_table(items, rnd)
    expert = None
    if expert_maps:
        _, won = belief_rollout([it.formula for it in items],
                                maps_to_layout([it.map for it in items]), expert_maps, seed)
        expert = success_table(items, won.tolist())
    classes = [k for k in planner if k not in ("classes", "all")]
    counts = {c: sum(it.cls == c for it in items) for c in classes}
    out = {
        "episodes": len(items),
        "success_rate": planner["all"],
        "random_success_rate": random_["all"],
        "oracle_success_rate": 1.0,
        "mean_episode_length": sum(lengths) / len(lengths),
        "per_class": {
            c: {"episodes": counts[c], "success_rate": planner[c], "random": random_[c],
                "oracle": 1.0, **({"window_expert": expert[c]} if expert else {})}
            for c in classes
        },
    }
    if expert:
        out["window_expert_success_rate"] = expert["all"]
    return out


def table(result: dict) -> str:
    """The result as a plain-text table."""
    expert = "window_expert_success_rate" in result
    rows = [("set", "episodes", "planner", "random", "oracle") + (("window expert",) * expert)]
    for c, r in result["per_class"].items():
        rows.append((c, str(r["episodes"]), f"{r['success_rate']:.1%}", f"{r['random']:.1%}",
                     "100.0%") + ((f"{r['window_expert']:.1%}",) if expert else ()))
    rows.append(("all", str(result["episodes"]), f"{result['success_rate']:.1%}",
                 f"{result['random_success_rate']:.1%}", "100.0%")
                + ((f"{result['window_expert_success_rate']:.1%}",) if expert else ()))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(x.ljust(w) for x, w in zip(r, widths, strict=True)) for r in rows)


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--checkpoint", required=True, help="planner file (run.export or "
                    "runs/<name>/checkpoint.pt)")
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--formulas", help="one infix formula per line")
    src.add_argument("--split", help="JSON Lines with formula, class, demos[].map")
    ap.add_argument("--episodes", type=int, default=None,
                    help="episodes per formula (--formulas, default 10) or at most per line "
                         "(--split, default all demos)")
    ap.add_argument("--seed", type=int, default=0, help="maps (--formulas) and random policy")
    ap.add_argument("--window-expert", type=int, default=0, metavar="MAPS",
                    help="also run the window-limited expert with MAPS consistent maps per "
                         "step (0: off; 8 takes ~1 min for 800 episodes)")
    ap.add_argument("--json", action="store_true", help="print JSON instead of a table")


def main(args: argparse.Namespace) -> int:
    torch.set_num_threads(1)
    if args.episodes is not None and args.episodes < 1:
        raise EvalError(f"--episodes must be >= 1, got {args.episodes}")
    if args.window_expert < 0:
        raise EvalError(f"--window-expert must be >= 0, got {args.window_expert}")
    net = load_checkpoint_planner(args.checkpoint)
    skipped: list[str] = []
    if args.formulas:
        items, skipped = items_from_formulas(args.formulas, args.episodes or 10, args.seed)
        if not items:
            raise EvalError(f"no formula of {args.formulas} is feasible on the maps drawn")
    else:
        items = items_from_split(args.split, args.episodes)
    result = {"checkpoint": str(args.checkpoint), **evaluate_items(net, items, args.seed,
                                                                  args.window_expert),
              "skipped": skipped}
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(table(result))
        for s in skipped:
            print(f"skipped (no feasible map): {s}", file=sys.stderr)
    return 0


# ------------------------------------------------------------------------------ learning curve
def plot_curve(run: str | Path, out: str | Path) -> Path:
    """The learning curve of a run: training success (sampled policy, all training formulas,
    smoothed) and greedy held-out success (six classes pooled, general) against frames; for a
    run of imitation epochs only, held-out success and NLL against epochs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    train = read_scalars(run, "train/success_rate")
    if not train and read_scalars(run, "imitation/eval_classes"):  # imitation only: per epoch
        return plot_scalars(Path(run), Path(out), ("imitation/eval_classes",
                                                   "imitation/eval_general"),
                            ("imitation/loss_imitation",), left_label="held-out success",
                            right_label="imitation NLL", title=f"{Path(run).name}: imitation")
    if not train:
        raise EvalError(f"no logged scalars under {run}/csv (is it a planner run directory?)")
    fig, ax = plt.subplots(figsize=(7, 4))
    frames, values = zip(*train, strict=True)
    k = max(1, len(values) // 50)
    smooth = [sum(values[max(0, i - k + 1): i + 1]) / len(values[max(0, i - k + 1): i + 1])
              for i in range(len(values))]
    ax.plot([f / 1e6 for f in frames], smooth, color="0.6", label="train (sampled, smoothed)")
    for key, label, style in [("eval/classes", "held-out six classes (greedy)", "-o"),
                              ("eval/general", "held-out general <= 10 symbols (greedy)", "-s")]:
        pts = read_scalars(run, key)
        if pts:
            ax.plot([f / 1e6 for f, _ in pts], [v for _, v in pts], style, markersize=3,
                    label=label)
    rnd = read_scalars(run, "random/all")
    if rnd:
        ax.axhline(rnd[-1][1], color="k", linestyle=":", label="random policy (held-out)")
    ax.set_xlabel("frames (millions)")
    ax.set_ylabel("success rate")
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(f"Planner A2C: {Path(run).name}")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def add_curve_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--run", required=True, help="a planner run directory (runs/<name>)")
    ap.add_argument("--out", required=True, help="PNG to write")


def curve_main(args: argparse.Namespace) -> int:
    print(plot_curve(args.run, args.out))
    return 0
