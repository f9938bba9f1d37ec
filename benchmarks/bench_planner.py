"""Planner throughput: one batched step over 256 mixed formulas vs the same formulas one by one.

Both runs do the same work: every formula is stepped ``--steps`` times (inference, no grad), the
tree schedule rebuilt each step as in a collector. Rates are formula-steps per second, measured in
one process on one thread, best of ``--rounds`` alternating rounds. A last line times the
training-style sequence mode (``[batch, steps]``, forward and backward). ``--memory H`` times a
planner that also reads the memory of seen cells (``memory_hidden=H``); ``--hidden H`` sets the
observation and GRU widths (docs/spec.md §4.1: 64).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_planner.py [--batch 256] [--steps 20]
        [--memory 64] [--hidden 64]
"""

from __future__ import annotations

import argparse
import random
import time

import torch

from ltl_torchrl.envs.formula_tensors import tree_tensors
from ltl_torchrl.envs.layout import sample
from ltl_torchrl.envs.memory import recall, see
from ltl_torchrl.ltl import ground, sample_mixed
from ltl_torchrl.models.planner import CompositionalPlanner
from ltl_torchrl.models.planner_arch import flatten_observation

TREE = ("op", "children", "parent", "height", "num_nodes")


def run(net, obs, trees, steps):
    """``steps`` planner steps of each batch in ``trees`` (obs rows sliced to match)."""
    with torch.inference_mode():
        for _ in range(steps):
            start = 0
            for tree in trees:
                n = tree["op"].shape[0]
                hidden, out = tree["state"]
                _, _, hidden, out = net(obs[start:start + n], tree, hidden, out)
                tree["state"] = (hidden, out)
                start += n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rounds", type=int, default=3, help="alternating timing rounds")
    ap.add_argument("--memory", type=int, default=0, help="memory_hidden (0: no memory input)")
    ap.add_argument("--hidden", type=int, default=64, help="obs_hidden and rnn_hidden")
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    rng = random.Random(args.seed)
    forms = [ground(sample_mixed(rng)[1]) for _ in range(args.batch)]
    m = max(f.size for f in forms)
    net = CompositionalPlanner(memory_hidden=args.memory, obs_hidden=args.hidden,
                               rnn_hidden=args.hidden)
    w, ob = sample(args.batch, torch.Generator().manual_seed(args.seed))
    memory = recall(w.grid, w.agent, see(w.agent)) if args.memory else None
    obs = flatten_observation(ob.window, ob.inventory, ob.facing, memory)

    def batches(groups):
        out = []
        for g in groups:
            f = tree_tensors(g, m)["formula"]
            out.append({**{k: f[k] for k in TREE}, "state": (None, None)})
        return out

    batched = batches([forms])
    single = batches([[f] for f in forms])
    run(net, obs, batched, 2)  # warm-up
    run(net, obs, single[:8], 2)

    # alternate the two modes; the best round of each (the machine may be shared)
    t_batched = t_single = float("inf")
    for _ in range(args.rounds):
        t0 = time.perf_counter()
        run(net, obs, batches([forms]), args.steps)
        t_batched = min(t_batched, time.perf_counter() - t0)
        t0 = time.perf_counter()
        run(net, obs, batches([[f] for f in forms]), args.steps)
        t_single = min(t_single, time.perf_counter() - t0)

    # training-style: sequence mode over [batch, steps] with autograd, forward + backward
    f = batched[0]
    tree_seq = {k: f[k].unsqueeze(1).expand(f[k].shape[0], args.steps, *f[k].shape[1:])
                for k in TREE}
    obs_seq = obs.unsqueeze(1).expand(-1, args.steps, -1)
    t_train = float("inf")
    for _ in range(args.rounds):
        t0 = time.perf_counter()
        emb, _, _ = net.unroll(obs_seq, tree_seq, return_states=False)
        logits, value = net.heads(emb)
        (logits.logsumexp(-1).sum() + value.sum()).backward()
        t_train = min(t_train, time.perf_counter() - t0)

    work = args.batch * args.steps
    sizes = [f.size for f in forms]
    print(f"formulas: {args.batch} grounded sample_mixed, nodes {min(sizes)}..{max(sizes)} "
          f"(mean {sum(sizes) / len(sizes):.1f}), padded to M={m}; {args.steps} steps each; "
          f"memory_hidden {args.memory}")
    print(f"batched  (batch {args.batch}): {work / t_batched:10.0f} formula-steps/s "
          f"({1e3 * t_batched / args.steps:.2f} ms per batch step)")
    print(f"one by one (batch 1):  {work / t_single:10.0f} formula-steps/s "
          f"({1e3 * t_single / work:.2f} ms per step)")
    print(f"speed-up: {t_single / t_batched:.1f}x   (torch threads: {torch.get_num_threads()})")
    print(f"sequence mode [{args.batch}, {args.steps}] forward+backward: "
          f"{work / t_train:10.0f} formula-steps/s")


if __name__ == "__main__":
    main()
