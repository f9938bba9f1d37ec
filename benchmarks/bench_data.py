"""Benchmark of the machine-generated dataset (docs/spec.md §3): full generation time, and the
oracle against plain exhaustive search on the same problems. Prints markdown tables.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_data.py [--skip-full] [--problems N]

- Full dataset: ``generate(1000 commands, 3 demos, machine, seed 0)`` in process (imports
  excluded), target <= 60 s on 2 cores.
- Oracle vs exhaustive: grammar formulas on docs/spec.md §2.5 maps whose shortest demonstration
  has 1..6 steps. Exhaustive search is iterative deepening over all ``5**d`` action sequences,
  each depth batched through the same ``world.step`` and the same vectorised DFA table
  (``TransitionCache``), so the comparison isolates the search strategy (BFS with dead-state
  pruning and duplicate merging vs enumeration). Both run in this process, on warm caches, and
  must agree on every length.
"""

from __future__ import annotations

import argparse
import itertools
import random
import time
from collections import defaultdict

import torch

from ltl_torchrl.data import MACHINE_GRAMMAR, TransitionCache, generate, solve, solve_batch
from ltl_torchrl.data.product import letter_codes
from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.layout import sample_layout
from ltl_torchrl.envs.maps import layout_to_maps, maps_to_layout
from ltl_torchrl.ltl import BASE_ATOMS, ground, parse


def exhaustive(formula, m, max_depth, cache):
    """Smallest number of actions whose trace is accepted (None if none <= max_depth)."""
    grid, agent, facing = maps_to_layout([m])
    initial = cache.initial([formula])
    for d in range(max_depth + 1):
        seqs = torch.tensor(list(itertools.product(range(5), repeat=d)), dtype=torch.int64)
        n = max(len(seqs), 1)
        world, obs = W.start(grid.expand(n, -1, -1), agent.expand(n, -1), facing.expand(n))
        g = cache.step(initial.expand(n), letter_codes(obs.propositions))
        for t in range(d):
            world, obs = W.step(world, seqs[:, t])
            g = cache.step(g, letter_codes(obs.propositions))
        if bool(cache.accepting[g].any()):
            return d
    return None


def short_problems(count, max_len, seed=0):
    """(grounded formula, map, length) with a shortest demonstration of 1..max_len steps."""
    rng, gen = random.Random(seed), torch.Generator().manual_seed(seed)
    by_len = defaultdict(list)
    per = max(1, count // max_len)
    while sum(min(len(v), per) for v in by_len.values()) < per * max_len:
        formulas = [ground(parse(MACHINE_GRAMMAR.sample(rng).formula)) for _ in range(200)]
        req = torch.tensor([[a in f.atoms() for a in BASE_ATOMS] for f in formulas])
        layout = sample_layout(len(formulas), gen, required=req)
        sols = solve_batch(formulas, layout, gen, horizon=max_len)
        for f, m, s in zip(formulas, layout_to_maps(*layout), sols, strict=True):
            if s is not None and not s.at_start:
                by_len[len(s.actions)].append((f, m, len(s.actions)))
    return [p for d in sorted(by_len) for p in by_len[d][:per]]


def bench_search(count, max_len):
    problems = short_problems(count, max_len)
    cache = TransitionCache()
    for f, m, _ in problems:  # warm the DFA tables for both methods (untimed)
        exhaustive(f, m, max_len, cache)
        solve(f, m, torch.Generator().manual_seed(0))
    rows = defaultdict(lambda: [0, 0.0, 0.0])
    for f, m, length in problems:
        t = time.perf_counter()
        got = solve_batch([f], [m], torch.Generator().manual_seed(0), cache=cache)[0]
        t_oracle = time.perf_counter() - t
        t = time.perf_counter()
        want = exhaustive(f, m, max_len, cache)
        t_exhaustive = time.perf_counter() - t
        assert want == length == len(got.actions), (str(f), m, want, length)
        rows[length][0] += 1
        rows[length][1] += t_oracle
        rows[length][2] += t_exhaustive
    t = time.perf_counter()
    solve_batch([f for f, _, _ in problems], [m for _, m, _ in problems],
                torch.Generator().manual_seed(0), cache=cache)  # fmt: skip
    t_batched = time.perf_counter() - t
    return rows, t_batched, len(problems)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--skip-full", action="store_true")
    parser.add_argument("--problems", type=int, default=60)
    parser.add_argument("--max-len", type=int, default=6)
    args = parser.parse_args()
    torch.set_num_threads(1)

    if not args.skip_full:
        t = time.perf_counter()
        ds = generate(num_commands=1000, demos=3, variant="machine", seed=0)
        elapsed = time.perf_counter() - t
        rej = ds.stats["rejection"]
        print("## Full dataset (1,000 commands x 3 demos, machine, seed 0)\n")
        print("| measure | value |\n|---|---:|")
        print(f"| generation time (s), target <= 60 | {elapsed:.1f} |")
        print(f"| maps drawn | {rej['maps_drawn']:,} |")
        print(f"| maps without a demonstration | {rej['maps_without_demonstration']:,} |")
        print(f"| maps satisfied at step 0 | {rej['maps_satisfied_at_start']:,} |")
        print(f"| commands resampled | {rej['commands_resampled']:,} |")
        print(f"| rounds | {rej['rounds']} |\n")

    rows, t_batched, n = bench_search(args.problems, args.max_len)
    title = f"{n} problems, shortest demonstration 1..{args.max_len} steps"
    print(f"## Oracle vs exhaustive search ({title})\n")
    print("| length | problems | exhaustive ms/problem | oracle ms/problem | exhaustive / oracle |")
    print("|---:|---:|---:|---:|---:|")
    tot = [0, 0.0, 0.0]
    for length in sorted(rows):
        k, o, e = rows[length]
        tot = [tot[0] + k, tot[1] + o, tot[2] + e]
        print(f"| {length} | {k} | {1e3 * e / k:.1f} | {1e3 * o / k:.1f} | {e / o:.1f}x |")
    k, o, e = tot
    print(f"| all | {k} | {1e3 * e / k:.1f} | {1e3 * o / k:.1f} | {e / o:.1f}x |")
    print(f"\nOracle batched over all {n} problems at once: {1e3 * t_batched / n:.2f} ms/problem "
          f"({e / t_batched:.1f}x faster than exhaustive one by one).")  # fmt: skip


if __name__ == "__main__":
    main()
