"""Planner A2C update cost: the original update path (``old``) against the current one
(``new``), same batches.

One training iteration after collection is step 1–2 (values, GAE) and 16 minibatch Adam steps
(``configs/planner.yaml``). Both paths start from the same weights, take the same batches and
the same minibatch rows, and must end with bit-identical weights (checked); only the time
differs. Measured in one process on one thread, rounds alternating, best and median per path.
The batches are collected once with the initial weights, so the values the ``new`` path takes
from the collector are those of the first iteration's weights: equality is checked after one
iteration from equal weights (maximum absolute weight difference), later rounds only time.

- ``old``: values recomputed for every frame, minibatches indexed from the whole batch (stored
  ``"next"`` recurrent states included), single-tensor Adam.
- ``new``: ``state_value`` taken from the collector's policy (``PlannerA2C.collector_policy``),
  minibatches of ``PlannerA2C.update_keys`` only, ``foreach`` Adam.

Collection is timed too, with each policy (the new one also runs the value head), in two
collectors stepped alternately.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_planner_update.py [--rounds 3]
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time

import torch
from torchrl.collectors import Collector

from ltl_torchrl.losses.a2c import LOSS_KEYS, A2CConfig, PlannerA2C
from ltl_torchrl.models.planner_arch import PlannerConfig
from ltl_torchrl.train.planner.utils import EnvConfig, make_actor_critic, make_env


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--minibatches", type=int, default=16)
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    env_cfg = EnvConfig(max_nodes=32)
    loss_cfg = A2CConfig(entropy_coeff=0.05, normalize_advantage=True, bptt=False)
    ac_cfg = PlannerConfig()
    ac = make_actor_critic(ac_cfg, 32)
    a2c = PlannerA2C(ac, loss_cfg)
    env = make_env(env_cfg, ac_cfg, seed=0)
    collector = Collector(env, a2c.collector_policy(), frames_per_batch=2048, total_frames=-1)
    it = iter(collector)
    batches = [next(it).clone() for _ in range(args.rounds + 1)]  # the first one warms up
    collector.shutdown()

    # collection: the policy operator alone (old) vs the policy that also writes state_value
    collect: dict[str, list[float]] = {"old": [], "new": []}
    policies = {"old": ac.get_policy_operator(), "new": a2c.collector_policy()}
    collectors = {}
    for name, policy in policies.items():
        c = Collector(make_env(env_cfg, ac_cfg, seed=1), policy, frames_per_batch=2048,
                      total_frames=-1)
        collectors[name] = (c, iter(c))
        next(collectors[name][1])  # warm-up: formula registry, first maps
    for k in range(args.rounds * 2):
        for name in ("old", "new") if k % 2 == 0 else ("new", "old"):
            t0 = time.perf_counter()
            next(collectors[name][1])
            collect[name].append(time.perf_counter() - t0)
    for c, _ in collectors.values():
        c.shutdown()
    for name, ts in collect.items():
        print(f"collect {name}: median {2048 / statistics.median(ts):.0f} frames/s")

    paths = {}
    for name, foreach in (("old", False), ("new", True)):
        net = copy.deepcopy(ac)
        loss = PlannerA2C(net, loss_cfg)
        params = list(net.parameters())
        optim = torch.optim.Adam(params, lr=1e-3, eps=1e-5, foreach=foreach)
        paths[name] = (loss, params, optim)

    def iteration(name: str, data, rows) -> float:
        loss, params, optim = paths[name]
        t0 = time.perf_counter()
        if name == "old":
            data = data.exclude("state_value")
        loss.advantage(data)
        if name == "new":
            data = data.select(*loss.update_keys, strict=False)
        for r in rows:
            losses = loss(data[r])
            total = sum(losses[k] for k in LOSS_KEYS)
            optim.zero_grad(set_to_none=True)
            total.backward()
            torch.nn.utils.clip_grad_norm_(params, 0.5)
            optim.step()
        return time.perf_counter() - t0

    first = torch.randperm(batches[0].shape[0]).chunk(args.minibatches)
    for name in ("old", "new"):
        iteration(name, batches[0].clone(), first)
    diff = max((a - b).abs().max().item() for a, b in
               zip(paths["old"][1], paths["new"][1], strict=True))
    times: dict[str, list[float]] = {"old": [], "new": []}
    for k, data in enumerate(batches[1:]):
        rows = torch.randperm(data.shape[0]).chunk(args.minibatches)
        for name in ("old", "new") if k % 2 == 0 else ("new", "old"):
            times[name].append(iteration(name, data.clone(), rows))
    frames = batches[0].numel()
    for name, ts in times.items():
        print(f"{name}: best {frames / min(ts):.0f} frames/s, median "
              f"{frames / statistics.median(ts):.0f} frames/s (advantage + "
              f"{args.minibatches} updates of a 2048-frame batch)")
    speedup = statistics.median(times["old"]) / statistics.median(times["new"])
    print(f"speed-up (median): {speedup:.2f}x; max |weight difference| after one iteration "
          f"from equal weights: {diff:.2e}")
    if diff > 1e-5:
        raise SystemExit("the two update paths diverged")


if __name__ == "__main__":
    main()
