"""What the 5×5 window allows: the planner beside the window-limited expert, with and without
a memory of the cells seen so far (``ltl_torchrl.data.belief``).

The expert draws ``--maps`` maps consistent with what it knows at each step and takes the
action that begins a shortest continuation on most of them. With memory it knows every cell
that has been in view; without, only the current window and the cells it stood on or used.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/window_expert.py \
        [--split checkpoints/planner_heldout_large.jsonl] [--maps 8]
"""

from __future__ import annotations

import argparse

import torch

from ltl_torchrl.data.belief import belief_rollout
from ltl_torchrl.envs.maps import maps_to_layout
from ltl_torchrl.eval.planner import items_from_split, load_checkpoint_planner
from ltl_torchrl.train.planner.utils import run_episodes, success_table


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", default="checkpoints/planner_heldout.jsonl")
    ap.add_argument("--checkpoint", default="checkpoints/planner.pt")
    ap.add_argument("--maps", type=int, default=8, help="consistent maps per step")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    torch.set_num_threads(1)
    items = items_from_split(args.split, None)
    layout = maps_to_layout([it.map for it in items])
    formulas = [it.formula for it in items]
    columns = {"planner": success_table(items, run_episodes(
        load_checkpoint_planner(args.checkpoint), items, greedy=True)[0])}
    for name, memory in (("window expert", True), ("without memory", False)):
        _, won = belief_rollout(formulas, layout, args.maps, args.seed, memory=memory)
        columns[name] = success_table(items, won.tolist())
    print(f"{args.checkpoint} on {args.split}, expert over {args.maps} maps per step:\n")
    print("| set | " + " | ".join(columns) + " |")
    print("|---|" + "---:|" * len(columns))
    for key in columns["planner"]:
        print(f"| {key} | " + " | ".join(f"{100 * c[key]:.1f} %" for c in columns.values())
              + " |")


if __name__ == "__main__":
    main()
