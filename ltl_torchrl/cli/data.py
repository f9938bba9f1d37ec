"""``python -m ltl_torchrl.data``: generate, describe and check datasets.

    python -m ltl_torchrl.data generate --out DIR [--seed S] [--num-commands N] [--demos K]
                                        [--variant machine|open|everyday]
                                        [--max-tries R] [--negation]
    python -m ltl_torchrl.data stats DIR
    python -m ltl_torchrl.data check FILE [FILE ...] [--require-formula]

Also ``ltl-data``. ``generate`` is the one command that generates a dataset (the pipeline's
``data`` step calls the same :func:`ltl_torchrl.data.generate`). Errors are printed as one line
(``error: ...``) with exit code 2.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import torch

from ltl_torchrl.data.check import check_file
from ltl_torchrl.data.dataset import (
    DEFAULT_MAX_TRIES,
    VARIANTS,
    dataset_stats,
    generate,
    stats_table,
)
from ltl_torchrl.data.io import SPLITS, DatasetError, load_commands


def _generate(args) -> None:
    torch.set_num_threads(1)
    start = time.perf_counter()
    ds = generate(
        num_commands=args.num_commands,
        demos=args.demos,
        variant=args.variant,
        seed=args.seed,
        max_tries=args.max_tries,
        negation=args.negation,
        progress=not args.quiet,
    )
    ds.save(args.out)
    elapsed = time.perf_counter() - start
    rej = ds.stats["rejection"]
    print(f"wrote {args.out}/{{{','.join(SPLITS)}}}.jsonl and stats.json in {elapsed:.1f} s")
    print(
        f"maps drawn {rej['maps_drawn']}: {rej['maps_without_demonstration']} without a "
        f"demonstration, {rej['maps_satisfied_at_start']} satisfied at step 0; "
        f"{rej['commands_resampled']} commands resampled"
    )
    print(stats_table(ds.stats))


def _stats(args) -> None:
    directory = args.dir
    if not os.path.isdir(directory):
        raise ValueError(f"{directory}: not a directory")
    splits = {s: load_commands(os.path.join(directory, f"{s}.jsonl")) for s in SPLITS}
    stats = dataset_stats(splits)
    print(stats_table(stats))
    saved = os.path.join(directory, "stats.json")
    if os.path.exists(saved):
        with open(saved, encoding="utf-8") as f:
            meta = json.load(f)
        ov, rej = meta.get("split_overlap", {}), meta.get("rejection", {})
        print()
        print(f"variant {meta.get('variant')}, seed {meta.get('seed')}, "
              f"{meta.get('demos_per_command')} demos per command")  # fmt: skip
        if ov:
            print(f"test formulas also in train/val: {ov['test_formulas_in_train_or_val']} "
                  f"of {ov['test_formulas']}")  # fmt: skip
        if "test_phrasings_in_train" in ov:
            print(f"test phrasings also in train: {ov['test_phrasings_in_train']} "
                  f"of {ov['test_phrasings']}")  # fmt: skip
        if rej:
            resampled = {c: k for c, k in rej["commands_resampled_by_class"].items() if k}
            print(f"maps drawn {rej['maps_drawn']} (no demonstration "
                  f"{rej['maps_without_demonstration']}, satisfied at step 0 "
                  f"{rej['maps_satisfied_at_start']}); commands resampled "
                  f"{rej['commands_resampled']} {resampled}")  # fmt: skip
    d = stats["demo_length"]
    print(f"demonstration length {d['mean']:.1f} ± {d['sd']:.1f} (max {d['max']})")


def _check(args) -> None:
    for path in args.files:
        r = check_file(path, require_formula=args.require_formula)
        print(
            f"{path}: OK: {r['commands']} commands ({r['with_formula']} with a formula), "
            f"{r['demos']} demos replay to their traces and satisfy their formulas"
            + (
                f"; {r['satisfied_at_start']} already satisfied at step 0"
                if r["satisfied_at_start"]
                else ""
            )  # fmt: skip
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m ltl_torchrl.data", description=__doc__.split("\n")[0]
    )
    sub = parser.add_subparsers(dest="command", required=True)
    g = sub.add_parser("generate", help="generate the machine dataset into a directory")
    g.add_argument("--out", required=True, help="output directory")
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--num-commands", type=int, default=1000)
    g.add_argument("--demos", type=int, default=3, help="environments per command")
    g.add_argument("--variant", choices=VARIANTS, default="machine")
    g.add_argument("--max-tries", type=int, default=DEFAULT_MAX_TRIES,
                   help="maps drawn per command before it is replaced")  # fmt: skip
    g.add_argument("--negation", action="store_true", help="enable the negation productions")
    g.add_argument("--quiet", action="store_true", help="no progress bar")
    g.set_defaults(run=_generate)
    s = sub.add_parser("stats", help="print the dataset table of a generated directory")
    s.add_argument("dir")
    s.set_defaults(run=_stats)
    c = sub.add_parser("check", help="validate, replay and check acceptance of dataset files")
    c.add_argument("files", nargs="+")
    c.add_argument("--require-formula", action="store_true")
    c.set_defaults(run=_check)
    args = parser.parse_args(argv)
    try:
        args.run(args)
    except (DatasetError, ValueError, RuntimeError, OSError) as e:
        print(f"error: {e}".splitlines()[0], file=sys.stderr)
        return 2
    return 0
