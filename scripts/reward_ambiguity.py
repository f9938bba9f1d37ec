"""How well does each weak-supervision reward single out the true formula, and how well can any?

For training commands, a candidate set — the true formula, its confusable variants (every
temporal chain replaced by none, ``F``, ``G`` or ``G F``; its one-edit neighbours), the
supervised parser's beam and random valid formulas — is scored by every reward
(``--rewards``: the planner's likelihood of the paper, the rational and the
maximum-entropy demonstrators, ``data.demonstrators``), each
without and with a size prior (``R · size_decay ** tokens``). Per class it reports, for
each reward (ties: values within a relative 1e-6):

- ``top``: the truth is among the best-rewarded candidates;
- ``unique``: every best-rewarded candidate is equivalent to the truth (LTL_f, the Exact
  metric): a perfect optimiser of the reward reaches Exact on this command;
- ``first``: every best-rewarded candidate is first-acceptance equivalent to the truth
  (``ltl.first_acceptance_equivalent``: first satisfied at the same step of every trace, so
  an episode under either ends alike);
- ``rank``: the truth's rank among the accepted non-equivalent rivals (0 best, 1 worst);

and two ceilings that hold whatever the learner does with the demonstrations:

- ``tied``: some non-equivalent rival gets exactly the truth's reward under every exact
  demonstrator model measured (rational, maxent);
- ``indistinguishable``: some non-equivalent rival is first-acceptance equivalent to the
  truth, so no demonstration (an episode ends at its first acceptance) can tell them apart.
  ``100 - indistinguishable`` is the Exact that demonstrations alone identify; the rest can
  only come from the words, which other commands share (the describer, the generator).

    python scripts/reward_ambiguity.py [--split data/machine/train.jsonl] [--commands 100]
        [--rewards planner rational maxent] [--size-decay 0.97] [--planner checkpoints/planner.pt]
"""

from __future__ import annotations

import argparse
import math
from collections import defaultdict

import torch

from ltl_torchrl.data import load_commands
from ltl_torchrl.data.demonstrators import MaxEntScorer, RationalScorer
from ltl_torchrl.envs.formula_mask import FormulaMask, random_formulas
from ltl_torchrl.envs.parse_env import FormulaRewards
from ltl_torchrl.ltl import Formula, equivalent, first_acceptance_equivalent, neighbours
from ltl_torchrl.models import load_parser, load_planner
from ltl_torchrl.models.reward import PlannerScorer

REWARDS = ("planner", "rational", "maxent")
EXACT = ("rational", "maxent")  # the exact demonstrator models
CHAINS = ((), ("F",), ("G",), ("G", "F"))


def variants(f: Formula, atoms) -> set[Formula]:
    """``f`` with every maximal ``F``/``G`` chain replaced by each of ``CHAINS``, and its
    one-edit neighbours: the formulas a demonstration is most likely to confuse with it."""

    def rebuild(g: Formula, chain) -> Formula:
        if g.op in ("F", "G"):
            while g.op in ("F", "G"):
                g = g.children[0]
            g = rebuild(g, chain)
            for op in reversed(chain):
                g = Formula(op, (g,))
            return g
        if not g.children:
            return g
        return Formula(g.op, tuple(rebuild(c, chain) for c in g.children))

    return {rebuild(f, c) for c in CHAINS} | set(neighbours(f, atoms))


def candidates(commands, parser, args):
    """Per command: the truth first, then the accepted distinct candidates."""
    vocab = parser.formulas
    gen = torch.Generator().manual_seed(args.seed)
    mask = FormulaMask(vocab, args.budget)
    with torch.no_grad():
        enc = parser.encode(*parser.tokenize([c.sentence for c in commands]))
        beams = parser.beam(enc, width=10)[0]
    accept = FormulaRewards([[d.trace for d in c.demos] for c in commands])
    out = []
    for i, c in enumerate(commands):
        cands = {vocab.decode(r) for r in random_formulas(mask, args.random, gen).tolist()}
        cands |= {vocab.decode(r) for r in beams[i].tolist() if any(r)}
        cands |= variants(c.parsed, vocab.atoms)
        cands.discard(c.parsed)
        cands = [f for f in sorted(cands, key=str) if f is not None and accept.accepted(i, f)]
        out.append([c.parsed, *cands])
    return out


def scorer(name, commands, args):
    demos = [c.demos for c in commands]
    if name == "planner":
        return PlannerScorer(load_planner(args.planner), demos)
    if name == "rational":
        return RationalScorer(demos, epsilon=args.epsilon)
    return MaxEntScorer(demos, epsilon=args.epsilon, slack=args.slack)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", default="data/machine/train.jsonl")
    ap.add_argument("--commands", type=int, default=100)
    ap.add_argument("--rewards", nargs="+", default=list(REWARDS), choices=REWARDS)
    ap.add_argument("--planner", default="checkpoints/planner.pt")
    ap.add_argument("--parser", default="checkpoints/parser-supervised.pt")
    ap.add_argument("--random", type=int, default=256, help="random candidates per command")
    ap.add_argument("--budget", type=int, default=12, help="their length budget (tokens)")
    ap.add_argument("--size-decay", type=float, default=0.97, help="the size prior's factor")
    ap.add_argument("--epsilon", type=float, default=0.01, help="the demonstrators' ε")
    ap.add_argument("--slack", type=int, default=2, help="maxent: steps beyond each demo")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    if not 0 < args.size_decay <= 1:
        ap.error(f"--size-decay must be in (0, 1], got {args.size_decay}")
    torch.set_num_threads(1)
    commands = load_commands(args.split, require_formula=True)[: args.commands]
    cands = candidates(commands, load_parser(args.parser), args)
    pairs = [(i, f) for i, fs in enumerate(cands) for f in fs]
    values = {}  # reward name -> [pairs] raw value (no prior)
    for name in args.rewards:
        s = scorer(name, commands, args)
        values[name] = s([i for i, _ in pairs], [f for _, f in pairs]).double().tolist()
    offsets = [0]
    for fs in cands:
        offsets.append(offsets[-1] + len(fs))
    exact = [n for n in args.rewards if n in EXACT]  # ties of a neural planner are chance
    stats: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
    for i, (c, fs) in enumerate(zip(commands, cands, strict=True)):
        truth = fs[0]
        rivals = [j for j in range(1, len(fs)) if not equivalent(fs[j], truth)]
        same = {j: first_acceptance_equivalent(fs[j], truth) for j in range(len(fs))}
        for name in args.rewards:
            raw = values[name][offsets[i]: offsets[i + 1]]
            for prior in ("none", "size"):
                r = [v * (args.size_decay ** f.size if prior == "size" else 1.0)
                     for v, f in zip(raw, fs, strict=True)]
                best = [j for j in range(len(fs)) if math.isclose(r[j], max(r), rel_tol=1e-6)]
                key = f"{name}+{prior}"
                for cls in ("all", c.cls):
                    stats[key][f"top/{cls}"].append(0 in best)
                    stats[key][f"unique/{cls}"].append(all(j not in rivals for j in best))
                    stats[key][f"first/{cls}"].append(all(same[j] for j in best))
                    stats[key][f"rank/{cls}"].append(
                        sum(r[j] > r[0] for j in rivals) / max(len(rivals), 1))
        tied = bool(exact) and any(all(math.isclose(values[n][offsets[i] + j],
                                                    values[n][offsets[i]], rel_tol=1e-6)
                                       for n in exact) for j in rivals)
        for cls in ("all", c.cls):
            stats["ceiling"][f"tied/{cls}"].append(tied)
            stats["ceiling"][f"indistinguishable/{cls}"].append(any(same[j] for j in rivals))
    classes = ["all", *sorted({c.cls for c in commands})]
    print(f"{len(commands)} commands of {args.split}; candidates: truth + beam 10 of "
          f"{args.parser} + {args.random} random (budget {args.budget}), accepted only: "
          f"{sum(map(len, cands)) / len(cands):.1f} per command; size prior "
          f"{args.size_decay} ** tokens; ε {args.epsilon}, maxent slack {args.slack}")
    print("| reward | figure | " + " | ".join(classes) + " |")
    print("|---|---|" + "---:|" * len(classes))
    for key, figs in stats.items():
        for fig in dict.fromkeys(k.split("/")[0] for k in figs):
            scale, fmt = (1, "{:.2f}") if fig == "rank" else (100, "{:.1f}")
            cells = [figs[f"{fig}/{cls}"] for cls in classes]
            label = f"ceiling ({'/'.join(exact)} ties)" if key == "ceiling" else key
            print(f"| {label} | {fig} | " + " | ".join(
                fmt.format(scale * sum(v) / len(v)) for v in cells) + " |")


if __name__ == "__main__":
    main()
