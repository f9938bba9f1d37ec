"""Where the planner fails on its held-out episodes, and how much its 5×5 window forces.

The oracle sees the whole 7×7 map; the planner sees the window around the robot (docs/spec.md §2).
For each held-out episode (``checkpoints/planner_heldout.jsonl``), the planner's greedy
execution is labelled with the oracle's advice (:func:`ltl_torchrl.data.oracle.optimal_actions`)
and the script prints, per set:

- ``failed``, ``hidden``, ``never seen``: failures; those whose first non-optimal action was
  taken while an object the formula names was outside the window; and those where such an
  object had not been in the window at any step so far (a memory of seen cells cannot help);
- success when every named object is in view at step 0 and when one is not;
- ``lost at step 1``: executions whose first action already leaves no way to succeed, and the
  *first-step bound*: among maps the docs/spec.md §2.5 sampler could have drawn that show the
  same step-0 observation and on which the formula is feasible, the share on which the best
  first action keeps it satisfiable (within the 19 steps left), averaged over episodes. No
  policy that sees the window loses less at step 1 in expectation; later steps are not bounded.

Those maps are drawn by rejection: the sampler's layouts with the named objects required, the
robot put at the episode's cell and facing (weighted by 1 / empty cells, the sampler's chance
of putting it there), kept when the window is the episode's; the episode's own map (itself a
draw of that posterior) is always one of them. With few maps an episode's maximum is biased
upwards, so the bound errs on the generous side.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/planner_failures.py [--samples 30] [--checkpoint P]
"""

from __future__ import annotations

import argparse
import collections

import torch

from ltl_torchrl.data.belief import named_kinds
from ltl_torchrl.data.oracle import N_ACTIONS, optimal_actions
from ltl_torchrl.envs import world as W
from ltl_torchrl.envs.actions import pad_actions
from ltl_torchrl.envs.layout import sample_layout
from ltl_torchrl.envs.maps import maps_to_layout
from ltl_torchrl.eval.planner import items_from_split, load_checkpoint_planner
from ltl_torchrl.models import rollout


def views(grid: torch.Tensor, agent: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Bool ``[n, 6]`` per kind: on the grid inside the window, and on the grid outside it."""
    cell = torch.arange(W.CELLS)
    far = ((cell // W.SIZE - agent[:, :1]).abs() > 2) | ((cell % W.SIZE - agent[:, 1:]).abs() > 2)
    on = grid.flatten(1).unsqueeze(-1) == torch.arange(1, W.N_OBJECTS + 1)  # [n, 49, 6]
    return (on & ~far.unsqueeze(-1)).any(1), (on & far.unsqueeze(-1)).any(1)


def hidden(grid: torch.Tensor, agent: torch.Tensor, named: torch.Tensor) -> torch.Tensor:
    """Bool ``[n]``: some kind with ``named [n, 6]`` lies on the grid outside the window."""
    return (views(grid, agent)[1] & named).any(1)


def posterior_maps(grid, agent, facing, required, want, gen, draws=20000, rounds=20):
    """Up to ``want`` sampler layouts (and weights) with the robot at ``agent``/``facing`` whose
    step-0 window equals the one of ``grid`` (``grid`` itself first)."""
    _, obs = W.start(grid[None], agent[None], facing[None])
    here = agent[0] * W.SIZE + agent[1]
    kept = [grid[None]]
    while rounds and sum(map(len, kept)) < want:
        rounds -= 1
        g, _, _ = sample_layout(draws, gen, required.expand(draws, -1))
        g = g[g.flatten(1)[:, here] == W.EMPTY]
        _, o = W.start(g, agent.expand(len(g), -1), facing.expand(len(g)))
        kept.append(g[(o.window == obs.window).flatten(1).all(1)])
    g = torch.cat(kept)[:want]
    return g, 1.0 / (W.CELLS - (g.flatten(1) != W.EMPTY).sum(1)).float()


def first_step_bound(formula, grid, agent, facing, required, samples, gen) -> float:
    """The best first action's share of the posterior maps on which the formula stays
    satisfiable (module docstring)."""
    g, w = posterior_maps(grid, agent, facing, required, samples, gen)
    n = len(g)
    first = torch.arange(N_ACTIONS).repeat_interleave(n)
    layout = (g.repeat(N_ACTIONS, 1, 1), agent.expand(len(first), -1), facing.expand(len(first)))
    optimal, distance = optimal_actions([formula] * len(first), layout,
                                        torch.stack([first, torch.zeros_like(first)], 1),
                                        torch.full((len(first),), 2))
    feasible = distance[:n, 0] > 0
    now = (distance[:, 0] == 1) & optimal[torch.arange(len(first)), 0, first]
    alive = ((distance[:, 1] > 0) | now).view(N_ACTIONS, n) & feasible
    return float(((alive.float() * w).sum(1) / (feasible.float() * w).sum()).max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", default="checkpoints/planner_heldout.jsonl")
    ap.add_argument("--checkpoint", default="checkpoints/planner.pt")
    ap.add_argument("--samples", type=int, default=30, help="posterior maps per episode (0: "
                    "no first-step bound)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    torch.set_num_threads(1)
    items = items_from_split(args.split, None)
    net = load_checkpoint_planner(args.checkpoint)
    out = rollout(net, [it.formula for it in items], [it.map for it in items], greedy=True,
                  grounded=False)
    formulas = out["formulas"]
    grid, agent, facing = maps_to_layout([it.map for it in items])
    named = named_kinds(formulas)
    actions = pad_actions(out["actions"], W.HORIZON)
    lengths = torch.tensor([len(a) for a in out["actions"]])
    optimal, distance = optimal_actions(formulas, (grid, agent, facing), actions, lengths)
    rows = torch.arange(len(items))
    off = ~optimal.gather(-1, actions.unsqueeze(-1))[..., 0] & (distance > 0)  # [N, T]
    first_off = torch.where(off.any(1), off.float().argmax(1), torch.zeros_like(lengths))
    world, _ = W.start(grid, agent, facing)
    agent_at = [world.agent]
    grid_at = [world.grid]
    for t in range(W.HORIZON - 1):
        world, _ = W.step(world, actions[:, t])
        agent_at.append(world.agent)
        grid_at.append(world.grid)
    agent_at, grid_at = torch.stack(agent_at, 1), torch.stack(grid_at, 1)
    far_then = views(grid_at[rows, first_off], agent_at[rows, first_off])[1] & named  # [N, 6]
    hidden_then = far_then.any(1)
    seen = torch.stack([views(grid_at[:, t], agent_at[:, t])[0] for t in range(W.HORIZON)], 1)
    seen_by = seen.cummax(1).values[rows, first_off]  # [N, 6] in view at some step <= then
    never_seen = (far_then & ~seen_by).any(1)
    hidden_start = hidden(grid, agent, named)
    now = (distance[:, 0] == 1) & optimal[rows, 0, actions[:, 0]]
    lost_first = ~out["success"] & ~now & (distance[:, 1] == 0)
    gen = torch.Generator().manual_seed(args.seed)
    groups: dict[str, list[int]] = collections.defaultdict(list)
    for i, it in enumerate(items):
        groups[it.cls].append(i)
    groups["six classes"] = [i for i, it in enumerate(items) if it.cls != "general"]
    bound = {}
    if args.samples:
        for i, f in enumerate(formulas):
            bound[i] = first_step_bound(f, grid[i], agent[i], facing[i], named[i:i + 1],
                                        args.samples, gen)
    print(f"{args.checkpoint} on {args.split}:\n")
    print("| set | episodes | success | failed (hidden, never seen) | success, all in view / "
          "not | lost at step 1 | first-step bound |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for name, idx in groups.items():
        idx = torch.tensor(idx)
        ok, fail = out["success"][idx], ~out["success"][idx]
        view = ~hidden_start[idx]

        def rate(mask, ok=ok):
            return f"{100 * ok[mask].float().mean():.0f} % ({int(mask.sum())})"
        b = f"{100 * sum(bound[int(i)] for i in idx) / len(idx):.1f} %" if bound else "–"
        print(f"| {name} | {len(idx)} | {100 * ok.float().mean():.1f} % | {int(fail.sum())} "
              f"({int((fail & hidden_then[idx]).sum())}, {int((fail & never_seen[idx]).sum())}) "
              f"| {rate(view)} / {rate(~view)} | "
              f"{100 * lost_first[idx].float().mean():.1f} % | {b} |")


if __name__ == "__main__":
    main()
