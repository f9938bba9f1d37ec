"""Reward throughput: the demonstrator models against the paper's planner scorer, in one run.

The same (command, formula) pairs — accepted formulas of the first ``--commands`` training
commands: the truth and the supervised parser's 10-beam — are scored, uncached, by the
``PlannerScorer`` (the learned planner's teacher-forced likelihood of the k demonstrations;
the reference), the ``RationalScorer`` (the oracle's shortest first actions at every
demonstrated step) and the ``MaxEntScorer`` (episode counts by dynamic programming). Rates are
pairs per second; ratios are against the planner scorer. Each scorer is timed on its second
pass over the pairs: the first fills its automaton tables (as in training, where the DFAs of
the common formulas are built once), and no scorer caches its values.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_rewards.py [--commands 48]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from ltl_torchrl.data import load_commands
from ltl_torchrl.data.demonstrators import MaxEntScorer, RationalScorer
from ltl_torchrl.envs.parse_env import FormulaRewards
from ltl_torchrl.models import PlannerScorer, load_parser, load_planner

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(ROOT / "data/machine/train.jsonl"))
    ap.add_argument("--parser", default=str(ROOT / "checkpoints/parser-supervised.pt"))
    ap.add_argument("--planner", default=str(ROOT / "checkpoints/planner.pt"))
    ap.add_argument("--commands", type=int, default=48)
    args = ap.parse_args()
    torch.set_num_threads(1)
    commands = load_commands(args.data, require_formula=True)[: args.commands]
    parser = load_parser(args.parser).eval()
    with torch.no_grad():
        beams = parser.beam(parser.encode(*parser.tokenize([c.sentence for c in commands])),
                            width=10)[0]
    accept = FormulaRewards([[d.trace for d in c.demos] for c in commands])
    pairs = sorted({(i, f) for i, c in enumerate(commands)
                    for f in [c.parsed, *(parser.formulas.decode(r) for r in beams[i].tolist())]
                    if f is not None and accept.accepted(i, f)}, key=lambda p: (p[0], str(p[1])))
    demos = [c.demos for c in commands]
    scorers = {"planner": PlannerScorer(load_planner(args.planner), demos),
               "rational": RationalScorer(demos), "maxent": MaxEntScorer(demos)}
    rates = {}
    for name, scorer in scorers.items():
        scorer([i for i, _ in pairs], [f for _, f in pairs])
        start = time.perf_counter()
        scorer([i for i, _ in pairs], [f for _, f in pairs])
        rates[name] = len(pairs) / (time.perf_counter() - start)
    print(f"{len(pairs)} accepted (command, formula) pairs of {len(commands)} commands "
          f"({sum(len(c.demos) for c in commands) / len(commands):.0f} demos each), uncached")
    for name, rate in rates.items():
        print(f"  {name:9s} {rate:8.1f} pairs/s   {rate / rates['planner']:6.2f}x the planner")


if __name__ == "__main__":
    main()
