"""The parser metrics of docs/spec.md §6 (paper §5.1), per prediction and aggregated per class.

For a command with true formula ``z``, demonstrations ``(e_i, y_i)`` (traces ``τ_i``) and a
predicted formula ``ẑ`` (``None`` when nothing could be predicted: every metric is 0):

- **Exec** — ``ground(ẑ)`` accepts every ``τ_i`` (per command).
- **Plan** — the planner run greedily on ``ẑ`` in ``e_i`` produces a trace that satisfies
  ``ground(z)`` (per *environment*: the fraction of (command, map) episodes).
- **Seq** — token-overlap F1 between the post-order tokens of ``ẑ`` and ``z``, as multisets:
  ``overlap = Σ_t min(#_ẑ(t), #_z(t))``, ``P = overlap / |ẑ|``, ``R = overlap / |z|``,
  ``F1 = 2PR / (P + R)`` (0 when nothing overlaps).
- **Exact** — ``ẑ`` and ``z`` are LTL_f-equivalent (``ltl.equivalent``; cached per pair), so
  ``G F a`` vs ``F G a`` counts as exact.

>>> from ltl_torchrl.ltl import parse
>>> round(seq_f1(parse("F (apple & tree)"), parse("F apple & F tree")), 4)  # P=4/4, R=4/5
0.8889
>>> exact(parse("G F apple"), parse("F G apple"))
True
"""

from __future__ import annotations

import statistics
from collections import Counter
from collections.abc import Mapping, Sequence
from functools import lru_cache

from ltl_torchrl.data.grammar import tokenize
from ltl_torchrl.envs.parse_env import accepts_all
from ltl_torchrl.ltl import Formula, accepts, construction, equivalent, ground, syntactic_class

METRICS = ("exec", "plan", "seq", "exact")


def seq_f1(pred: Formula | None, true: Formula) -> float:
    """Multiset token-overlap F1 of the post-order tokens (module docstring)."""
    if pred is None:
        return 0.0
    p, t = Counter(pred.rpn()), Counter(true.rpn())
    overlap = sum((p & t).values())
    if overlap == 0:
        return 0.0
    precision, recall = overlap / pred.size, overlap / true.size
    return 2 * precision * recall / (precision + recall)


@lru_cache(maxsize=1 << 16)
def exact(pred: Formula | None, true: Formula) -> bool:
    """LTL_f equivalence of prediction and truth (cached)."""
    return pred is not None and equivalent(pred, true)


def executes(pred: Formula | None, traces: Sequence) -> bool:
    """Exec: the grounded prediction accepts every demonstration trace."""
    return pred is not None and accepts_all(pred, traces)


def satisfies_true(true: Formula, trace: Sequence) -> bool:
    """Plan's check of one episode: its trace satisfies the grounded *true* formula."""
    return accepts(ground(true), trace)


def plan_episodes(planner, predictions: Sequence[Formula | None], commands: Sequence
                  ) -> list[list[bool]]:
    """Per command, per demo map: did the planner's greedy episode on the prediction satisfy
    the grounded true formula? (One batched ``planner_api.rollout`` over every episode.)"""
    from ltl_torchrl.models.planner_api import rollout  # eval is the last layer

    rows = [(i, d.map) for i, (p, c) in enumerate(zip(predictions, commands, strict=True))
            if p is not None for d in c.demos]
    out = [[False] * len(c.demos) for c in commands]
    if rows:
        result = rollout(planner, [predictions[i] for i, _ in rows], [m for _, m in rows])
        seen: Counter = Counter()
        for (i, _), trace in zip(rows, result["traces"], strict=True):
            out[i][seen[i]] = satisfies_true(commands[i].parsed, trace)
            seen[i] += 1
    return out


def construction_label(formula: Formula, cls: str | None) -> str:
    """``until``, ``sequence`` or ``avoid`` when a part of ``formula`` has that shape
    (``ltl.construction``, first in that order), else the command's class (its syntactic
    class when it has none, else ``general``)."""
    parts = constructions_of(formula)
    found = next((c for c in ("until", "sequence", "avoid") if c in parts), None)
    return found or cls or syntactic_class(formula) or "general"


def constructions_of(formula: Formula) -> set[str]:
    """The everyday constructions (``ltl.construction``) among the parts of ``formula``."""
    return {construction(f) for f in formula.subformulas()} - {None}


def novelty_labels(commands: Sequence, train: Sequence) -> list[str]:
    """Per command, what is new to the ``train`` commands: ``unseen construction`` when its
    formula has a construction (sequencing, until, avoidance) that no training formula has,
    else ``unseen word`` when it says a word no training sentence says, else ``seen words``."""
    words = {w for c in train for w in tokenize(c.sentence)}
    shapes = set().union(*(constructions_of(c.parsed) for c in train))
    return ["unseen construction" if constructions_of(c.parsed) - shapes
            else "unseen word" if set(tokenize(c.sentence)) - words else "seen words"
            for c in commands]


def score_predictions(commands: Sequence, predictions: Sequence[Formula | None],
                      planner=None, plan: Sequence[Sequence[bool]] | None = None,
                      groups: Mapping[str, Sequence[str]] | None = None) -> dict:
    """Exec / Plan / Seq / Exact over ``commands`` (``data.Command`` with formulas), overall
    and per class: ``{"overall": {...}, "by_class": {cls: {...}}}``, each with ``n``
    (commands), ``n_envs`` and the four metrics as fractions in [0, 1] (``plan`` only with a
    ``planner`` or precomputed ``plan`` episode results). ``groups`` (a label per command
    under each name) adds ``by_<name>`` the same way."""
    if plan is None and planner is not None:
        plan = plan_episodes(planner, predictions, commands)
    rows = []
    for k, (c, p) in enumerate(zip(commands, predictions, strict=True)):
        true = c.parsed
        rows.append({
            "cls": c.cls or "unknown",
            "exec": float(executes(p, [d.trace for d in c.demos])),
            "seq": seq_f1(p, true),
            "exact": float(exact(p, true)),
            "plan": None if plan is None else list(map(float, plan[k])),
        })
    by_class = {cls: _aggregate([r for r in rows if r["cls"] == cls])
                for cls in sorted({r["cls"] for r in rows})}
    out = {"overall": _aggregate(rows), "by_class": by_class}
    for name, labels in (groups or {}).items():
        out[f"by_{name}"] = {
            g: _aggregate([r for r, x in zip(rows, labels, strict=True) if x == g])
            for g in sorted(set(labels))}
    return out


def plan_only(commands: Sequence, traces: Sequence[Sequence]) -> dict:
    """Plan for agents that act without a formula (the seq2seq baseline): ``traces`` holds,
    per command, one trace per demo map."""
    plan = [[satisfies_true(c.parsed, t) for t in ts] for c, ts in zip(commands, traces,
                                                                       strict=True)]
    rows = [{"cls": c.cls or "unknown", "plan": list(map(float, p))}
            for c, p in zip(commands, plan, strict=True)]
    by_class = {cls: _aggregate([r for r in rows if r["cls"] == cls])
                for cls in sorted({r["cls"] for r in rows})}
    return {"overall": _aggregate(rows), "by_class": by_class}


def _aggregate(rows: list[dict]) -> dict:
    n = len(rows)
    out: dict = {"n": n}
    for m in ("exec", "seq", "exact"):
        if rows and m in rows[0]:
            out[m] = sum(r[m] for r in rows) / max(n, 1)
    if rows and rows[0].get("plan") is not None:
        envs = [v for r in rows for v in r["plan"]]
        out["n_envs"] = len(envs)
        out["plan"] = sum(envs) / max(len(envs), 1)
    return out


def spread(overalls: Sequence[dict]) -> dict:
    """Mean, sample standard deviation, min and max of each metric over several runs' overall
    aggregates (seeds of one recipe): ``{metric: {"mean", "sd", "min", "max"}}``, with
    ``runs``. A metric missing from any run is left out; one run has ``sd`` 0."""
    out: dict = {"runs": len(overalls)}
    for m in METRICS:
        values = [o[m] for o in overalls if m in o]
        if not values or len(values) < len(overalls):
            continue
        sd = statistics.stdev(values) if len(values) > 1 else 0.0
        out[m] = {"mean": statistics.fmean(values), "sd": sd, "min": min(values),
                  "max": max(values)}
    return out


def format_table(reports: dict[str, dict], classes: bool = False,
                 runs: dict | None = None, by: Sequence[str] = ()) -> str:
    """A markdown table (percent) of ``{row name: score_predictions(...)}``, with rows per
    class (``classes``) and per label of each grouping in ``by``; ``runs`` (a :func:`spread`)
    adds a last row of mean ± sd over the rows."""
    head = "| | " + " | ".join(m.capitalize() for m in METRICS) + " |"
    lines = [head, "|---|" + "---:|" * len(METRICS)]

    def row(name, agg):
        cells = [f"{100 * agg[m]:.1f}" if m in agg else "–" for m in METRICS]
        return f"| {name} (n={agg['n']}) | " + " | ".join(cells) + " |"

    for name, rep in reports.items():
        lines.append(row(name, rep["overall"]))
        for group in ("class",) * classes + tuple(by):
            lines += [row(f"{name} · {g}", agg) for g, agg in rep.get(f"by_{group}", {}).items()]
    if runs is not None:
        cells = [f"{100 * runs[m]['mean']:.1f} ± {100 * runs[m]['sd']:.1f}" if m in runs
                 else "–" for m in METRICS]
        lines.append(f"| mean ± sd of {runs['runs']} runs | " + " | ".join(cells) + " |")
    return "\n".join(lines)
