"""How well does the weak-supervision reward single out the true formula? (issue #6)

For training commands, score a candidate set — the true formula, the supervised parser's
beam, and random valid formulas — with ``R(z, E)`` (acceptance of every demo, then the
planner's mean likelihood of the demonstrated actions, SPEC §5) and report how often the
best-rewarded candidate is equivalent to the truth, and the truth's rank among the accepted
candidates. A perfect optimiser of ``R`` can reach no higher Exact than this.
``--early-factor`` and ``--size-decay`` measure the trainer's ``weak.early_factor`` and
``weak.size_decay`` variants of the reward.

    python scripts/reward_ambiguity.py [--split data/machine/train.jsonl] [--commands 100]
        [--planner checkpoints/planner.pt] [--parser checkpoints/parser-supervised.pt]
        [--early-factor 1.0] [--size-decay 1.0]
"""

from __future__ import annotations

import argparse
import statistics
from collections import defaultdict

import torch

from ltl_torchrl.data import load_commands
from ltl_torchrl.envs.formula_mask import FormulaMask, random_formulas
from ltl_torchrl.envs.parse_env import FormulaRewards
from ltl_torchrl.ltl import equivalent
from ltl_torchrl.models import load_parser, load_planner
from ltl_torchrl.models.reward import PlannerScorer


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", default="data/machine/train.jsonl")
    ap.add_argument("--commands", type=int, default=100)
    ap.add_argument("--planner", default="checkpoints/planner.pt")
    ap.add_argument("--parser", default="checkpoints/parser-supervised.pt")
    ap.add_argument("--random", type=int, default=256, help="random candidates per command")
    ap.add_argument("--budget", type=int, default=12, help="their length budget (tokens)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--early-factor", type=float, default=1.0)
    ap.add_argument("--size-decay", type=float, default=1.0)
    args = ap.parse_args()
    torch.set_num_threads(1)
    commands = load_commands(args.split, require_formula=True)[: args.commands]
    scorer = PlannerScorer(load_planner(args.planner), [c.demos for c in commands])
    try:
        rewards = FormulaRewards([[d.trace for d in c.demos] for c in commands], scorer,
                                 early_factor=args.early_factor, size_decay=args.size_decay)
    except ValueError as err:
        ap.error(str(err))
    parser = load_parser(args.parser)
    vocab = parser.formulas
    gen = torch.Generator().manual_seed(args.seed)
    mask = FormulaMask(vocab, args.budget)
    top_ok, ranks, accepted_n = 0, [], []
    per_class: dict[str, list[bool]] = defaultdict(list)
    with torch.no_grad():
        enc = parser.encode(*parser.tokenize([c.sentence for c in commands]))
        beams = parser.beam(enc, width=10)[0]
    for i, c in enumerate(commands):
        truth = c.parsed
        cands = {vocab.decode(r) for r in random_formulas(mask, args.random, gen).tolist()}
        cands |= {vocab.decode(r) for r in beams[i].tolist() if any(r)}
        cands.discard(truth)
        cands = [truth, *sorted(cands, key=str)]
        r = rewards([i] * len(cands), cands)
        ok = r > 0
        accepted_n.append(int(ok.sum()))
        best = cands[int(r.argmax())]
        hit = equivalent(best, truth)
        top_ok += hit
        per_class[c.cls].append(hit)
        # the truth's rank among accepted candidates not equivalent to it (0 = best)
        rivals = [float(r[j]) for j in range(1, len(cands))
                  if ok[j] and not equivalent(cands[j], truth)]
        ranks.append(sum(v > float(r[0]) for v in rivals) / max(len(rivals), 1))
    n = len(commands)
    print(f"{n} commands of {args.split}; candidates: truth + beam 10 of {args.parser} + "
          f"{args.random} random (budget {args.budget}); reward: {args.planner}, early factor "
          f"{args.early_factor}, size decay {args.size_decay}")
    print(f"accepted candidates per command: {statistics.mean(accepted_n):.1f} (median "
          f"{statistics.median(accepted_n)})")
    print(f"argmax R is equivalent to the truth: {100 * top_ok / n:.1f} %")
    print(f"truth's rank among accepted rivals (0 = best, 1 = worst): mean "
          f"{statistics.mean(ranks):.2f}, median {statistics.median(ranks):.2f}")
    for cls, hits in sorted(per_class.items()):
        rate = 100 * sum(hits) / len(hits)
        print(f"  {cls:12s} {len(hits):4d} commands, argmax = truth {rate:5.1f} %")


if __name__ == "__main__":
    main()
