"""Planner execution throughput: ``models.rollout`` (the task env's ``rollout`` driven by the
planner) against the hand-written step loop it replaced, on the executions of DAgger rounds and
of the held-out evaluation.

The tasks are oracle demonstration tasks of ``make_demos`` (formula and start map), executed by
the released planner in chunks of ``--chunk`` rows (``run_episodes`` uses 512, ``dagger_rows``
2048), greedily and sampled (seeded). The reference loop steps every row of a chunk until all
are done, as ``rollout`` did before it used ``env.rollout``; the two alternate chunk by chunk
(the machine may be shared), each going first every other time (the first to meet a formula
builds its automaton, cached for the second), and their actions are checked equal. One
process, one thread, CPU time (``time.process_time``). Printed: executions per second of each
and their ratio.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_planner_rollout.py [--episodes 1024] \
        [--chunk 512] [--rounds 2]
"""

from __future__ import annotations

import argparse
import time

import torch

from ltl_torchrl.envs.formula_tensors import FORMULA_KEY, tree_tensors
from ltl_torchrl.envs.maps import layout_to_maps
from ltl_torchrl.envs.task import CraftTaskEnv
from ltl_torchrl.eval.planner import load_checkpoint_planner
from ltl_torchrl.ltl import parse
from ltl_torchrl.models import rollout
from ltl_torchrl.models.planner_arch import MEMORY_KEY, OBS_KEYS, TREE_FIELDS, flatten_observation
from ltl_torchrl.trainer.planner_utils import EnvConfig, make_demos


def step_loop(net, formulas, maps, greedy, generator) -> list[list[int]]:
    """The actions of the reference loop: ``env.step`` on every row until all are done."""
    n = len(formulas)
    env = CraftTaskEnv(ground=False, seed=0, memory=net.uses_memory)
    td = env.reset(maps=maps, formulas=formulas)
    tree = tree_tensors(formulas, max(f.size for f in formulas))[FORMULA_KEY]
    sched = net.schedule(*(tree[k] for k in TREE_FIELDS))
    active, lengths, acts = torch.ones(n, dtype=torch.bool), torch.zeros(n, dtype=torch.int64), []
    hidden = out = None
    with torch.no_grad():
        while bool(active.any()) and len(acts) < env.horizon:
            obs = flatten_observation(*(td[k] for k in OBS_KEYS),
                                      td[MEMORY_KEY] if net.uses_memory else None)
            emb, hidden, out = net.step(obs, sched, hidden, out)
            logp = torch.log_softmax(net.actor(emb), -1)
            a = (logp.argmax(-1) if greedy
                 else torch.multinomial(logp.exp(), 1, generator=generator).squeeze(-1))
            td["action"] = a
            td = env.step(td)["next"]
            acts.append(a)
            lengths += active
            active &= ~td["done"].reshape(n)
    acts = torch.stack(acts, 1)
    return [acts[i, :k].tolist() for i, k in enumerate(lengths.tolist())]


def execute(name: str, net, formulas, maps, greedy: bool, seed: int) -> list[list[int]]:
    """The actions of ``rollout`` (``name="env.rollout"``) or of the reference loop."""
    gen = torch.Generator().manual_seed(seed)
    if name == "env.rollout":
        return rollout(net, formulas, maps, greedy=greedy, grounded=True, generator=gen)["actions"]
    return step_loop(net, formulas, maps, greedy, gen)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=1024)
    ap.add_argument("--chunk", type=int, default=512)
    ap.add_argument("--rounds", type=int, default=2, help="passes over the tasks")
    ap.add_argument("--checkpoint", default="checkpoints/planner.pt")
    args = ap.parse_args()
    torch.set_num_threads(1)
    tasks = make_demos(EnvConfig(), args.episodes, seed=1)
    formulas = [parse(f) for f in tasks["formula_text"]]  # grounded
    maps = layout_to_maps(*(tasks[k] for k in ("grid", "agent", "facing")))
    net = load_checkpoint_planner(args.checkpoint).eval()
    chunks = [slice(lo, lo + args.chunk) for lo in range(0, len(formulas), args.chunk)]
    for greedy in (True, False):
        seconds = {"env.rollout": 0.0, "step loop": 0.0}
        for r in range(args.rounds):
            for k, c in enumerate(chunks):
                got = {}
                for name in sorted(seconds, reverse=(r + k) % 2 == 1):
                    t0 = time.process_time()
                    got[name] = execute(name, net, formulas[c], maps[c], greedy, c.start)
                    seconds[name] += time.process_time() - t0
                assert got["env.rollout"] == got["step loop"], "rollout and the loop disagree"
        total = args.rounds * len(formulas)
        for name, s in seconds.items():
            print(f"{'greedy' if greedy else 'sampled':>8} {name:>11}: {total / s:6.1f} "
                  f"executions/s ({s:.2f} s CPU)")
        print(f"{'':>8} env.rollout / step loop time: "
              f"{seconds['env.rollout'] / seconds['step loop']:.3f}")


if __name__ == "__main__":
    main()
