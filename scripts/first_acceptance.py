"""Exact up to first acceptance: how often a parser's formula ends every episode where the truth
does, on any trace (``ltl.first_acceptance_equivalent``), beside the paper's Exact.

Episodes stop at the first acceptance of their formula (docs/spec.md §2), so demonstrations
cannot tell apart formulas that are first satisfied at the same step of every trace (``F a``
and ``G F a``): this is the strongest meaning a parser can learn from them alone.

    python scripts/first_acceptance.py CHECKPOINT [CHECKPOINT ...]
        [--split data/machine/test.jsonl] [--beam 10]
"""

from __future__ import annotations

import argparse
import statistics
from collections import defaultdict

import torch

from ltl_torchrl.data import load_commands
from ltl_torchrl.ltl import equivalent, first_acceptance_equivalent
from ltl_torchrl.models import load_parser


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkpoints", nargs="+")
    ap.add_argument("--split", default="data/machine/test.jsonl")
    ap.add_argument("--beam", type=int, default=10)
    args = ap.parse_args()
    if args.beam < 1:
        ap.error(f"--beam must be >= 1, got {args.beam}")
    torch.set_num_threads(1)
    commands = load_commands(args.split, require_formula=True)
    rows = []
    for path in args.checkpoints:
        preds = load_parser(path).parse([c.sentence for c in commands], mode="beam",
                                        width=args.beam)
        hits: dict[str, list[tuple[bool, bool]]] = defaultdict(list)
        for c, p in zip(commands, preds, strict=True):
            pair = (p is not None and equivalent(p, c.parsed),
                    p is not None and first_acceptance_equivalent(p, c.parsed))
            hits["all"].append(pair)
            hits[c.cls].append(pair)
        rows.append(hits)
        cells = ", ".join(f"{k} {100 * statistics.fmean(e for e, _ in v):.1f} / "
                          f"{100 * statistics.fmean(f for _, f in v):.1f}"
                          for k, v in sorted(hits.items()))
        print(f"{path}: Exact / first-acceptance Exact: {cells}")
    if len(rows) > 1:
        for i, name in enumerate(("Exact", "first-acceptance Exact")):
            vals = [100 * statistics.fmean(h[i] for h in r["all"]) for r in rows]
            print(f"{name}: {statistics.fmean(vals):.1f} ± {statistics.stdev(vals):.1f} over "
                  f"{len(vals)} checkpoints")


if __name__ == "__main__":
    main()
