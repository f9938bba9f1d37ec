"""Random-action throughput of the Craft envs on one thread.

Measures, for N = 1, 64, 1024 worlds:

- ``CraftEnv``: ``env.step_and_maybe_reset`` in a loop (TorchRL's own auto-reset path: every
  episode ends at the 20-step horizon and is re-sampled), i.e. what a collector pays;
- the raw world functions (``world.step`` + ``layout.sample`` for finished rows), i.e. the
  rules alone, without TensorDict / EnvBase;
- ``CraftTaskEnv`` at N=1024 with a pool of sampled formulas (episodes end at success, failure
  or the horizon, so rows reset at different steps).

Prints a markdown table. Usage: ``python benchmarks/bench_craft.py [--seconds 2]``.
"""

from __future__ import annotations

import argparse
import os
import random
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch  # noqa: E402

from ltl_torchrl.envs import CraftEnv, CraftTaskEnv  # noqa: E402
from ltl_torchrl.envs import world as W  # noqa: E402
from ltl_torchrl.envs.layout import sample  # noqa: E402
from ltl_torchrl.ltl import sample_mixed  # noqa: E402

torch.set_num_threads(1)


def _actions(n: int, k: int = 64) -> torch.Tensor:
    return torch.randint(0, 5, (k, n), generator=torch.Generator().manual_seed(0))


def _rate(step_fn, n: int, seconds: float, repeats: int) -> float:
    """Best-of-``repeats`` steps/s (world-steps: ``n`` per call) of ``step_fn(i)``."""
    i = 0
    for _ in range(20):  # warm-up
        step_fn(i)
        i += 1
    best = 0.0
    for _ in range(repeats):
        calls, start = 0, time.perf_counter()
        while True:
            for _ in range(20):
                step_fn(i)
                i += 1
            calls += 20
            elapsed = time.perf_counter() - start
            if elapsed >= seconds / repeats:
                break
        best = max(best, calls * n / elapsed)
    return best


def bench_env(env, n: int, seconds: float, repeats: int) -> float:
    actions = _actions(n)
    state = {"td": env.reset()}

    def step(i):
        td = state["td"]
        td["action"] = actions[i % len(actions)]
        _, state["td"] = env.step_and_maybe_reset(td)

    return _rate(step, n, seconds, repeats)


def bench_world(n: int, seconds: float, repeats: int, horizon: int = W.HORIZON) -> float:
    actions = _actions(n)
    g = torch.Generator().manual_seed(0)
    state = {"world": sample(n, g)[0]}

    def step(i):
        world, _ = W.step(state["world"], actions[i % len(actions)])
        done = world.steps >= horizon
        if done.any():  # re-sample the finished rows, as the env's auto-reset does
            rows = done.nonzero().squeeze(-1)
            fresh, _ = sample(rows.numel(), g)
            world = W.World(*(x.index_copy(0, rows, y) for x, y in zip(world, fresh, strict=True)))
        state["world"] = world

    return _rate(step, n, seconds, repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="time per measurement")
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    parser.add_argument("--pool", type=int, default=64, help="formulas in the task pool")
    args = parser.parse_args()
    s, r = args.seconds, args.repeats

    rows = []
    for n in (1, 64, 1024):
        env_rate = bench_env(CraftEnv(batch_size=[n], seed=0), n, s, r)
        world_rate = bench_world(n, s, r)
        rows.append((n, env_rate, world_rate))
    rng = random.Random(0)
    pool = [sample_mixed(rng)[1] for _ in range(args.pool)]
    task_env = CraftTaskEnv(formulas=pool, batch_size=[1024], seed=0)
    task_rate = bench_env(task_env, 1024, s, r)

    env1, world1 = rows[0][1], rows[0][2]
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}, "
          f"best of {r} x {s / r:.1f} s\n")
    print("| N | CraftEnv steps/s | per-world speedup vs N=1 | world functions steps/s "
          "| speedup | EnvBase + TensorDict overhead per call |")
    print("|---:|---:|---:|---:|---:|---:|")
    for n, env_rate, world_rate in rows:
        overhead = (n / env_rate - n / world_rate) * 1e6
        print(f"| {n} | {env_rate:,.0f} | {env_rate / env1:,.0f}x | {world_rate:,.0f} "
              f"| {world_rate / world1:,.0f}x | {overhead:,.0f} us |")
    print(f"\nCraftTaskEnv, N=1024, pool of {args.pool} sampled formulas: "
          f"{task_rate:,.0f} steps/s ({task_env.table.num_states} DFA states, "
          f"{task_env.table.size:,} table entries)")


if __name__ == "__main__":
    main()
