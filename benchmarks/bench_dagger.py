"""DAgger labelling throughput: the oracle's advice on many visited states at once against one
execution at a time.

The states are those the released planner visits when it samples executions of training tasks
(oracle demonstration tasks of ``make_demos``). ``optimal_actions`` searches every state of
every execution at one step ``t`` as one batched BFS; the reference calls it on each execution
alone (the same searches, one small batch each). Both share nothing (a fresh automaton cache
each), the labels are checked equal, one process, one thread. Printed: labelled states per
second of each and their ratio (the reference is measured in the same run).

``--expert belief`` measures the window-limited expert's labels instead
(``data.belief.belief_actions``, ``--samples`` consistent maps per state); its random maps
differ between the two paths, so its labels are not compared.

``--collect`` measures the executions instead: a DAgger round's collection
(``train/planner/dagger.py:collect_executions``, ``TaskListEnv`` s on the collector factory)
with ``single`` and with ``multisync`` on 1 and 2 workers (worker start-up included, as in a
round), against ``models.rollout`` (``env.rollout`` in this process, partial steps) in the
same run. Printed: executed steps per second of each and their ratio to the reference.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_dagger.py [--episodes 256] \
        [--expert belief --samples 8]
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_dagger.py --collect [--episodes 2048]
"""

from __future__ import annotations

import argparse
import functools
import time

import torch

from ltl_torchrl.data.belief import belief_actions
from ltl_torchrl.data.oracle import optimal_actions
from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.actions import pad_actions
from ltl_torchrl.envs.maps import layout_to_maps
from ltl_torchrl.eval.planner import load_checkpoint_planner
from ltl_torchrl.ltl import parse
from ltl_torchrl.models import rollout
from ltl_torchrl.train.planner.config import Config
from ltl_torchrl.train.planner.dagger import collect_executions
from ltl_torchrl.train.planner.utils import EnvConfig, make_demos


def collection(net, tasks, formulas, maps) -> None:
    """Executed steps per second of a round's collection per collector kind, and of
    ``env.rollout`` in this process (the reference)."""
    cfg = Config()
    t0 = time.perf_counter()
    run = rollout(net, formulas, maps, greedy=False, grounded=True,
                  generator=torch.Generator().manual_seed(0))
    reference = sum(len(a) for a in run["actions"]) / (time.perf_counter() - t0)
    print(f"{'env.rollout':>14}: {reference:7.0f} steps/s (reference)")
    for kind, workers in (("single", 1), ("multisync", 1), ("multisync", 2)):
        cfg.collector.kind, cfg.collector.num_workers = kind, workers
        t0 = time.perf_counter()
        _, length = collect_executions(cfg, net, tasks, seed=0)
        rate = int(length.sum()) / (time.perf_counter() - t0)
        print(f"{kind + ' x' + str(workers):>14}: {rate:7.0f} steps/s, "
              f"{rate / reference:.2f}x the reference")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=256)
    ap.add_argument("--checkpoint", default="checkpoints/planner.pt")
    ap.add_argument("--expert", choices=("oracle", "belief"), default="oracle")
    ap.add_argument("--samples", type=int, default=8, help="belief: maps per state")
    ap.add_argument("--collect", action="store_true", help="time the executions instead")
    args = ap.parse_args()
    torch.set_num_threads(1)
    tasks = make_demos(EnvConfig(), args.episodes, seed=1)
    formulas = [parse(f) for f in tasks["formula_text"]]
    layout = tuple(tasks[k] for k in ("grid", "agent", "facing"))
    net = load_checkpoint_planner(args.checkpoint)
    if args.collect:
        return collection(net, tasks, formulas, layout_to_maps(*layout))
    run = rollout(net, formulas, layout_to_maps(*layout), greedy=False, grounded=True,
                  generator=torch.Generator().manual_seed(0))
    actions = pad_actions(run["actions"], W.HORIZON)
    lengths = torch.tensor([len(a) for a in run["actions"]])
    states = int(lengths.sum())

    if args.expert == "oracle":
        label = optimal_actions
    else:
        label = functools.partial(belief_actions, m=args.samples)

    t0 = time.perf_counter()
    batched = label(formulas, layout, actions, lengths)
    t_batched = time.perf_counter() - t0
    t0 = time.perf_counter()
    alone = [label(formulas[i: i + 1], tuple(x[i: i + 1] for x in layout),
                   actions[i: i + 1], lengths[i: i + 1]) for i in range(len(formulas))]
    t_alone = time.perf_counter() - t0
    if args.expert == "oracle":
        assert torch.equal(batched[0], torch.cat([a[0] for a in alone]))
        assert torch.equal(batched[1], torch.cat([a[1] for a in alone]))
    for name, seconds in (("batched", t_batched), ("one by one", t_alone)):
        print(f"{name:>10}: {states / seconds:8.0f} labelled states/s ({seconds:.1f} s)")
    print(f"{args.expert} batched / one by one: {t_alone / t_batched:.1f}x ({args.episodes} "
          f"executions, {states} states, success {run['success'].float().mean():.2f})")


if __name__ == "__main__":
    main()
