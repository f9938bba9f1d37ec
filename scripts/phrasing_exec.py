"""Exec on the open-lexicon test split, for test commands whose phrasing key no training
command has against the others: how much new phrasings cost a parser (docs/weak.md, "The open
split: new phrasings"). The files do not store the keys, so the split is regenerated from its
seed.

    python scripts/phrasing_exec.py CHECKPOINT [CHECKPOINT ...] [--data data/open] [--seed 0]
"""

from __future__ import annotations

import argparse

import torch

from ltl_torchrl.data import generate, load_commands
from ltl_torchrl.eval.metrics import executes
from ltl_torchrl.models import load_parser


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoints", nargs="+")
    ap.add_argument("--data", default="data/open", help="the generated open split")
    ap.add_argument("--seed", type=int, default=0, help="the seed it was generated with")
    args = ap.parse_args()
    torch.set_num_threads(1)
    ds = generate(variant="open", seed=args.seed)
    commands = load_commands(f"{args.data}/test.jsonl")
    if [c.sentence for c in commands] != [c.sentence for c in ds.splits["test"]]:
        raise SystemExit(f"{args.data}/test.jsonl is not the open split of seed {args.seed}")
    train = {ds.phrasings[c.id] for c in ds.splits["train"]}
    unseen = [ds.phrasings[c.id] not in train for c in commands]
    print(f"{sum(unseen)} of {len(commands)} test commands have a phrasing no training one has")
    for path in args.checkpoints:
        preds = load_parser(path).parse([c.sentence for c in commands])
        ok = [executes(f, [d.trace for d in c.demos]) for f, c in zip(preds, commands, strict=True)]
        parts = {k: [o for o, u in zip(ok, unseen, strict=True) if u == k] for k in (True, False)}
        print(f"{path}: Exec {100 * sum(parts[True]) / len(parts[True]):.1f} on unseen phrasings "
              f"(n={len(parts[True])}), {100 * sum(parts[False]) / len(parts[False]):.1f} on the "
              f"others (n={len(parts[False])})")


if __name__ == "__main__":
    main()
