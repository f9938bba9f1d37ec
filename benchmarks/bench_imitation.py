"""Behaviour-cloning throughput: batches of similar demonstration length against random batches.

One imitation step pads a batch to its longest demonstration, so random batches (oracle lengths
1–20, mean ~4.7) unroll the planner over mostly padding. :func:`length_batches` groups similar
lengths. Both orders cover the same demonstrations with the same batch size and take Adam steps
on ``PlannerImitation`` from the same weights; rounds alternate, one process, one thread.
Printed: demonstrations per second of each and their ratio (the reference is measured in the
same run).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_imitation.py [--demos 4096] [--rounds 3]
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time

import torch

from ltl_torchrl.losses.imitation import PlannerImitation, length_batches
from ltl_torchrl.models.planner import CompositionalPlanner
from ltl_torchrl.train.planner.utils import EnvConfig, make_demos


def epoch(net: CompositionalPlanner, demos, batches) -> float:
    """Seconds for one pass of Adam steps over ``batches``."""
    loss_fn = PlannerImitation(net)
    optim = torch.optim.Adam(net.parameters(), lr=1e-3, foreach=True)
    t0 = time.perf_counter()
    for rows in batches:
        losses = loss_fn(demos[rows])
        optim.zero_grad()
        (losses["loss_imitation"] + losses["loss_critic"]).backward()
        optim.step()
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demos", type=int, default=4096)
    ap.add_argument("--batch-size", type=int, default=128)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(1)
    demos = make_demos(EnvConfig(), args.demos, seed=0)
    torch.manual_seed(0)
    net = CompositionalPlanner()
    gen = torch.Generator().manual_seed(0)
    times: dict[str, list[float]] = {"random": [], "by length": []}
    for _ in range(args.rounds):
        random_batches = list(torch.randperm(args.demos, generator=gen).split(args.batch_size))
        times["random"].append(epoch(copy.deepcopy(net), demos, random_batches))
        bucketed = length_batches(demos["length"], args.batch_size, gen)
        times["by length"].append(epoch(copy.deepcopy(net), demos, bucketed))
    rate = {k: args.demos / statistics.median(v) for k, v in times.items()}
    for k, v in rate.items():
        print(f"{k:>10}: {v:8.0f} demonstrations/s (median of {args.rounds} epochs)")
    print(f"by length / random: {rate['by length'] / rate['random']:.2f}x "
          f"(mean demonstration length {demos['length'].float().mean():.2f})")


if __name__ == "__main__":
    main()
